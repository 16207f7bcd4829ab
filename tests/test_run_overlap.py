"""overlap_acting: acting and learning in two threads, with fixed hand-over points."""
import pytest

from main import main
from test_lifecycle import assert_resume_is_bit_for_bit, metrics_of, without_timings
from utils.background import BackgroundCall

TINY = ["test_interval=200", "test_nepisode=4", "batch_size_run=4", "train_every=50", "batch_size=4",
        "buffer_size=40", "log_interval=200", "runner_log_interval=100", "learner_log_interval=1",
        "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "subtask_dim=8", "chunk_length=16",
        "use_tensorboard=False", "keep_checkpoints=0"]
def test_background_call_returns_its_time_and_reraises():
    assert BackgroundCall(sum, [1, 2]).join() >= 0.0

    def fail(message):
        raise FloatingPointError(message)

    with pytest.raises(FloatingPointError, match="boom"):
        BackgroundCall(fail, "boom").join()


@pytest.mark.slow
@pytest.mark.parametrize("alg, env", [("diomix", "smax_3m"), ("ldsa", "mpe_spread")])
def test_same_seed_same_result_and_one_rollout_lag(tmp_path, alg, env):
    """Two overlapped runs of one seed log identical series; the sequential run of that seed
    differs (each rollout acts with the weights of one rollout earlier) and has one more
    training phase's updates (the last rollout's, which overlap leaves undone)."""
    runs = {}
    for name, overlap in (("a", True), ("b", True), ("seq", False)):
        assert main([f"--config={alg}", f"--env-config={env}", "with", *TINY, "t_max=600", "seed=4",
                     f"overlap_acting={overlap}", "save_model=False", f"local_results_path={tmp_path / name}"]) == 0
        (runs[name],) = metrics_of(tmp_path / name)
    assert without_timings(runs["a"]) == without_timings(runs["b"])
    assert runs["a"]["loss"]["values"] != runs["seq"]["loss"]["values"]
    assert 0 < len(runs["seq"]["loss"]["values"]) - len(runs["a"]["loss"]["values"]) <= 600 // 50


@pytest.mark.slow
def test_an_overlapped_run_resumes_bit_for_bit(tmp_path):
    assert_resume_is_bit_for_bit(main, ["--config=diomix", "--env-config=smax_3m", "with", *TINY, "seed=6",
                                        "overlap_acting=True", "save_model_interval=300"], tmp_path)


@pytest.mark.slow
def test_overlapped_diomix_learns_the_counting_env(tmp_path, counting_env_cli):
    results = tmp_path / "results"
    assert main(["--config=diomix", "--env-config=counting", "with", *TINY, "t_max=3000", "test_interval=1500",
                 "epsilon_anneal_time=1000", "train_every=25", "lr=0.005", "batch_size_run=2", "save_model=False",
                 "overlap_acting=True", f"local_results_path={results}"]) == 0
    (metrics,) = metrics_of(results)
    assert metrics["test_return_mean"]["values"][-1] >= 9.0
