"""LDSA end to end through the command line entry point, on tiny budgets."""
import pytest

from main import main
from tests_support import completed_run_metrics

TINY = ["t_max=300", "test_interval=150", "test_nepisode=4", "batch_size_run=2", "train_every=50", "batch_size=4",
        "buffer_size=20", "save_model=False", "use_tensorboard=False", "learner_log_interval=1",
        "rnn_hidden_dim=16", "subtask_dim=8", "mixing_embed_dim=8", "hypernet_embed=16", "chunk_length=16"]
LDSA_STATS = ("loss", "loss_td", "subtask_diversity", "selection_stability", "subtask_max_share", "test_return_mean")


@pytest.mark.slow
@pytest.mark.parametrize("alg", ["ldsa", "ldsa_pymarl"])
def test_ldsa_learns_the_counting_env(tmp_path, counting_env_cli, alg):
    """2 agents earn 1 per step for action 1 over 5 steps (test return 10 at best, ~3.7 for a
    uniform policy): whichever subtask head is selected must learn action 1."""
    results = tmp_path / "results"
    learn = ["t_max=3000", "test_interval=1500", "epsilon_anneal_time=1000", "train_every=25", "lr=0.005"]
    assert main([f"--config={alg}", "--env-config=counting", "with", *TINY, *learn, f"local_results_path={results}"]) == 0
    metrics = completed_run_metrics(results, "counting", alg, LDSA_STATS)
    assert metrics["test_return_mean"]["values"][-1] >= 9.0
    assert all(0.25 <= v <= 1.0 for v in metrics["subtask_max_share"]["values"])  # 4 subtasks
