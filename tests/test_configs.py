"""The shipped configs against the paper's Appendix tables, and the env-row rule of docs/config.md."""
import re

import pytest

from utils.config import CONFIG_DIR, META_KEYS, build_config, load_yaml

ALG_FILES = sorted(p.stem for p in (CONFIG_DIR / "algs").glob("*.yaml"))
# The keys an env config sets (config/envs/*.yaml): the paper's per-env rows and their budget.
ENV_ROWS = sorted({key for p in (CONFIG_DIR / "envs").glob("*.yaml") for key in load_yaml(p)}
                  - {"env", "env_args", *META_KEYS})
PAPER_ALGS = ("qmix", "vdn", "diomix", "diomix_vdn", "ldsa")

# Appendix Table 1 (SMAX) and Table 2 (MPE) as config keys (docs/config.md maps each row):
# num steps -> train_every = 8 envs x num steps and chunk_length = num steps; epsilon anneal time
# x 8 (env transitions).
SHARED_ROWS = {"batch_size_run": 8, "batch_size": 32, "epsilon_start": 1.0, "epsilon_finish": 0.05,
               "grad_norm_clip": 10.0, "target_update_interval": 200, "lr": 0.001, "optim_eps": 1e-5,
               "weight_decay": 1e-6, "gamma": 0.99}
TABLE_ROWS = {
    "smax_3m": {"train_every": 1024, "chunk_length": 128, "buffer_size": 3000, "t_max": 20_000_000, "rnn_hidden_dim": 256,
                "agent_init_scale": 1.0, "epsilon_anneal_time": 800_000, "test_nepisode": 32, "test_interval": 100_000},
    "mpe_spread": {"train_every": 200, "chunk_length": 25, "buffer_size": 5000, "t_max": 2_050_000, "rnn_hidden_dim": 64,
                   "agent_init_scale": 2.0, "epsilon_anneal_time": 80_000, "test_nepisode": 32, "test_interval": 100_000},
}
QMIX_ROWS = {"mixing_embed_dim": 64, "hypernet_embed": 256, "mixer_init_scale": 0.001}


def env_row_lines(alg: str) -> dict[str, str]:
    """The env-row keys an alg file sets, each with its line."""
    lines = (CONFIG_DIR / "algs" / f"{alg}.yaml").read_text().splitlines()
    return {m.group(1): line for line in lines if (m := re.match(r"^([a-z_]+):", line)) and m.group(1) in ENV_ROWS}


def test_the_env_rows_are_the_ones_the_paper_tables_vary():
    assert {"train_every", "buffer_size", "t_max", "rnn_hidden_dim", "epsilon_anneal_time"} <= set(ENV_ROWS)


@pytest.mark.parametrize("alg", ALG_FILES)
def test_an_alg_file_sets_no_env_row_unless_it_says_why(alg):
    unexplained = [line for line in env_row_lines(alg).values() if "# env row:" not in line]
    assert not unexplained, f"config/algs/{alg}.yaml sets env rows without '# env row: <why>': {unexplained}"


@pytest.mark.parametrize("alg", PAPER_ALGS)
def test_the_paper_algs_take_every_env_row_from_the_env(alg):
    assert env_row_lines(alg) == {}


@pytest.mark.parametrize("env", sorted(TABLE_ROWS))
@pytest.mark.parametrize("alg", PAPER_ALGS)
def test_the_paper_configs_hold_the_table_rows(alg, env):
    config = build_config(alg, env, [])
    expected = {**SHARED_ROWS, **TABLE_ROWS[env]}
    if config["mixer"] == "qmix":
        expected.update(QMIX_ROWS)
    if config["learner"] == "option_q_learner":
        expected["n_options"] = 4
    assert {key: config[key] for key in expected} == expected
    assert config["optimizer"] == "adamw"
    # JaxMARL's unit: a batch of 32 chunks of num-steps slots (docs/config.md)
    assert config["buffer_unit"] == "chunk"


@pytest.mark.parametrize("alg, mixer, option_mixer", [("diomix", "qmix", ""), ("diomix_vdn", "vdn", "vdn_state"),
                                                      ("diomix_quick", "qmix", "")])
def test_the_diomix_configs_wire_the_option_learner(alg, mixer, option_mixer):
    config = build_config(alg, "smax_3m", [])
    assert (config["mac"], config["agent"], config["learner"]) == ("option_mac", "option_rnn", "option_q_learner")
    assert (config["mixer"], config["option_mixer"]) == (mixer, option_mixer)
    assert config["option_value_loss"] == "advantage"
    assert build_config(alg, "smax_3m", ["beta_lambda=0", "option_value_loss=q"])["beta_lambda"] == 0.0
