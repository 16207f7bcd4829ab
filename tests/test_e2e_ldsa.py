"""LDSA end to end through the command line entry point, on tiny budgets."""
from pathlib import Path

import pytest

from main import main
from tests_support import completed_run_metrics
from utils.config import CONFIG_DIR

TINY = ["t_max=300", "test_interval=150", "test_nepisode=4", "batch_size_run=2", "train_every=50", "batch_size=4",
        "buffer_size=20", "save_model=False", "use_tensorboard=False", "learner_log_interval=0",
        "rnn_hidden_dim=16", "subtask_dim=8", "mixing_embed_dim=8", "hypernet_embed=16", "chunk_length=16"]
LDSA_STATS = ("loss", "loss_td", "subtask_diversity", "selection_stability", "subtask_max_share", "test_return_mean")


def finished_metrics(results: Path, label: str, alg: str) -> dict:
    metrics = completed_run_metrics(results, label, alg, LDSA_STATS)
    assert metrics["test_return_mean"]["steps"][-1] >= 300
    assert all(0.25 <= v <= 1.0 for v in metrics["subtask_max_share"]["values"])  # 4 subtasks
    # the option analytics of every test phase see all 4 subtasks, used or not; shares sum to 1
    usage = [metrics[f"test_option_usage_agent0_option{k}"]["values"][-1] for k in range(4)]
    assert sum(usage) == pytest.approx(1.0)
    return metrics


@pytest.mark.slow
def test_ldsa_trains_on_the_counting_env(tmp_path, counting_env_cli):
    results = tmp_path / "results"
    for alg in ("ldsa", "ldsa_pymarl"):
        overrides = TINY if alg == "ldsa" else [*TINY, "batch_size_run=1"]
        assert main([f"--config={alg}", "--env-config=counting", "with", *overrides, f"local_results_path={results}"]) == 0
        metrics = finished_metrics(results, "counting", alg)
        # 2 agents earn 1 per step for action 1 over 5 steps: a test return can only lie in [0, 10]
        assert all(0 <= v <= 10 for v in metrics["test_return_mean"]["values"])


@pytest.mark.slow
@pytest.mark.parametrize("env_config, label", [("mpe_spread", "mpe_spread"), ("smax_3m", "smax_3m")])
def test_ldsa_trains_on_a_paper_env(tmp_path, env_config, label):
    if not (CONFIG_DIR / "envs" / f"{env_config}.yaml").is_file():
        pytest.skip(f"config/envs/{env_config}.yaml is not written yet")
    results = tmp_path / "results"
    assert main(["--config=ldsa", f"--env-config={env_config}", "with", *TINY, f"local_results_path={results}"]) == 0
    finished_metrics(results, label, "ldsa")
