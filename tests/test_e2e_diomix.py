"""DIOMIX end to end through the command line entry point, on tiny budgets."""
import csv
import json
from pathlib import Path

import pytest

from main import main
from tests_support import completed_run_metrics
from tools.plot_options import main as plot_main
from utils.config import CONFIG_DIR, build_config

TINY = ["t_max=300", "test_interval=150", "test_nepisode=4", "batch_size_run=2", "train_every=50", "batch_size=4",
        "buffer_size=20", "save_model=False", "use_tensorboard=False", "learner_log_interval=0",
        "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "option_trace_episodes=2"]
DIOMIX_STATS = ("loss", "loss_td", "loss_omega", "loss_lambda", "td_error_abs", "option_td_error_abs",
                "test_return_mean", "test_option_duration_mean", "test_option_one_step_share",
                "test_option_switch_rate", "test_option_entropy_mean")


def finished_run(results: Path, label: str, alg: str) -> dict:
    """The metrics of the one completed run, after checking its DIOMIX stats and its traces."""
    metrics = completed_run_metrics(results, label, alg, DIOMIX_STATS)
    assert metrics["test_return_mean"]["steps"][-1] >= 300
    assert all(v >= 1.0 for v in metrics["test_option_duration_mean"]["values"])
    usage = [metrics[f"test_option_usage_agent0_option{k}"]["values"][-1] for k in range(4)]
    assert sum(usage) == pytest.approx(1.0)
    (trace_dir,) = (results / "option_traces").iterdir()
    traces = sorted(trace_dir.glob("*.csv"), key=lambda p: int(p.stem))
    assert int(traces[-1].stem) >= 300
    with open(traces[-1]) as f:
        rows = list(csv.DictReader(f))
    assert {row["episode"] for row in rows} == {"0", "1"}
    assert all(0 <= int(row["option"]) < 4 for row in rows)
    assert plot_main([str(traces[-1])]) == 0
    assert (trace_dir / f"{traces[-1].stem}_ep0_option_timeline.png").is_file()
    return metrics


@pytest.mark.slow
def test_diomix_trains_on_the_counting_env(tmp_path, counting_env_cli):
    results = tmp_path / "results"
    assert main(["--config=diomix", "--env-config=counting", "with", *TINY, f"local_results_path={results}"]) == 0
    metrics = finished_run(results, "counting", "diomix")
    # 2 agents earn 1 per step for action 1 over 5 steps: a test return can only lie in [0, 10]
    assert all(0 <= v <= 10 for v in metrics["test_return_mean"]["values"])
    assert json.loads(next((results / "option_traces").iterdir()).joinpath("action_names.json").read_text()) == \
        ["a0", "a1", "a2"]


@pytest.mark.slow
@pytest.mark.parametrize("alg", ["diomix", "diomix_vdn"])
@pytest.mark.parametrize("env_config, label", [("mpe_spread", "mpe_spread"), ("smax_3m", "smax_3m")])
def test_diomix_trains_on_a_paper_env(tmp_path, alg, env_config, label):
    if not (CONFIG_DIR / "envs" / f"{env_config}.yaml").is_file():
        pytest.skip(f"config/envs/{env_config}.yaml is not written yet")
    results = tmp_path / "results"
    assert main([f"--config={alg}", f"--env-config={env_config}", "with", *TINY, f"local_results_path={results}"]) == 0
    finished_run(results, label, alg)


@pytest.mark.parametrize("alg, mixer, option_mixer", [("diomix", "qmix", ""), ("diomix_vdn", "vdn", "vdn_state"),
                                                      ("diomix_quick", "qmix", "")])
def test_configs_hold_the_paper_rows(alg, mixer, option_mixer):
    config = build_config(alg, "mpe_spread", [])
    assert (config["mac"], config["agent"], config["learner"]) == ("option_mac", "option_rnn", "option_q_learner")
    assert (config["mixer"], config["option_mixer"]) == (mixer, option_mixer)
    shared = {"n_options": 4, "lr": 0.001, "optim_eps": 1e-5, "weight_decay": 1e-6, "grad_norm_clip": 10.0,
              "target_update_interval": 200, "gamma": 0.99, "batch_size": 32, "batch_size_run": 8,
              "epsilon_start": 1.0, "epsilon_finish": 0.05, "mixer_init_scale": 0.001,
              "option_value_loss": "advantage", "kappa": 0.1, "beta_omega": 1.0, "beta_lambda": 0.1}
    assert {key: config[key] for key in shared} == shared
    # the paper's mixer size (Table 1/2); the quick start uses PyMARL's smaller mixers (docs/diomix.md)
    assert config["mixing_embed_dim"] == (32 if alg == "diomix_quick" else 64)
    assert build_config(alg, "mpe_spread", ["beta_lambda=0", "option_value_loss=q"])["beta_lambda"] == 0.0
