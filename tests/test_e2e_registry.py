"""Every algorithm file on every registered env, end to end through the command line on a tiny
budget: adding a file to config/algs/ or an env to the registry adds it here."""
import csv

import pytest

from controllers import REGISTRY as mac_registry
from envs import REGISTRY as env_registry
from main import main
from tests_support import completed_run_metrics
from utils.config import CONFIG_DIR, build_config, load_layer

ALGS = sorted(p.stem for p in (CONFIG_DIR / "algs").glob("*.yaml"))
# one env config per registered env (the first by name, e.g. smax.yaml for smax)
ENV_CONFIGS = {}
for path in sorted((CONFIG_DIR / "envs").glob("*.yaml")):
    ENV_CONFIGS.setdefault(load_layer(CONFIG_DIR / "envs", path.stem)["env"], path.stem)
TINY = ["t_max=240", "test_interval=120", "test_nepisode=3", "batch_size_run=2", "train_every=40", "batch_size=3",
        "buffer_size=12", "save_model=False", "use_tensorboard=False", "learner_log_interval=1", "rnn_hidden_dim=8",
        "mixing_embed_dim=8", "hypernet_embed=8", "subtask_dim=8", "chunk_length=12", "option_trace_episodes=1"]
LEARNER_STATS = ("loss", "loss_td", "td_error_abs", "q_taken_mean", "target_mean", "grad_norm")


def test_every_registered_env_has_a_config():
    assert set(ENV_CONFIGS) == set(env_registry)


@pytest.mark.slow
@pytest.mark.parametrize("env", sorted(ENV_CONFIGS))
@pytest.mark.parametrize("alg", ALGS)
def test_alg_trains_and_tests_on_env(tmp_path, alg, env):
    env_config = ENV_CONFIGS[env]
    results = tmp_path / "results"
    assert main([f"--config={alg}", f"--env-config={env_config}", "with", *TINY, f"local_results_path={results}"]) == 0
    config = build_config(alg, env_config, TINY)
    label = f"{env}_{config['env_args']['map_name']}" if config["env_args"].get("map_name") else env
    metrics = completed_run_metrics(results, label, config["name"], (*LEARNER_STATS, "test_return_mean", "return_mean"))
    assert metrics["test_return_mean"]["steps"][-1] >= 240
    assert len(metrics["loss"]["values"]) >= 2  # updates ran (at least two training phases had data)
    mac = mac_registry[config["mac"]]
    if mac.executing_option_field is None:
        assert not any(key.startswith("test_option_") for key in metrics)
        return
    assert "test_option_duration_mean" in metrics and "test_option_switch_rate" in metrics
    (trace_dir,) = (results / "option_traces").iterdir()
    rows = list(csv.DictReader(open(sorted(trace_dir.glob("*.csv"), key=lambda p: int(p.stem))[-1])))
    n_options = config["n_options"] if config["mac"] == "option_mac" else config["n_subtasks"]
    assert rows and {int(row["option"]) for row in rows} <= set(range(n_options))
