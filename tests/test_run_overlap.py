"""overlap_acting: acting and learning in two threads, with fixed hand-over points."""
import pytest

from main import main
from test_lifecycle import after, metrics_of
from utils.background import BackgroundCall

TINY = ["test_interval=200", "test_nepisode=4", "batch_size_run=4", "train_every=50", "batch_size=4",
        "buffer_size=40", "log_interval=200", "runner_log_interval=100", "learner_log_interval=1",
        "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "subtask_dim=8", "chunk_length=16",
        "use_tensorboard=False", "keep_checkpoints=0"]
TIMINGS = ("env_steps_per_s", "collect_seconds", "train_seconds")


def without_timings(metrics: dict) -> dict:
    return {key: value for key, value in metrics.items() if key not in TIMINGS}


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
    args = ["--config=diomix", "--env-config=smax_3m", "with", *TINY, "seed=6", "overlap_acting=True",
            "save_model_interval=300"]
    assert main([*args, "t_max=900", f"local_results_path={tmp_path / 'straight'}"]) == 0
    (straight,) = metrics_of(tmp_path / "straight")
    short = tmp_path / "short"
    assert main([*args, "t_max=450", f"local_results_path={short}"]) == 0
    models = next(p for p in (short / "models").iterdir() if p.is_dir())
    assert main([*args, "t_max=900", f"local_results_path={short}", f"resume={models}"]) == 0
    resumed = metrics_of(short)[-1]
    step = max(int(p.name) for p in models.iterdir() if p.name.isdigit() and int(p.name) < 900)
    assert after(without_timings(resumed), step) == after(without_timings(straight), step)
    assert after(straight, step)["loss"]


@pytest.mark.slow
def test_overlapped_diomix_learns_the_counting_env(tmp_path, counting_env_cli):
    results = tmp_path / "results"
    assert main(["--config=diomix", "--env-config=counting", "with", *TINY, "t_max=3000", "test_interval=1500",
                 "epsilon_anneal_time=1000", "train_every=25", "lr=0.005", "batch_size_run=2", "save_model=False",
                 "overlap_acting=True", f"local_results_path={results}"]) == 0
    (metrics,) = metrics_of(results)
    assert metrics["test_return_mean"]["values"][-1] >= 9.0
