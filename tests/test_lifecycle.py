"""Run lifecycle: determinism, exact resume after SIGKILL, atomic checkpoints, bad inputs."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from hardening_support import sigkill_mid_checkpoint
from main import main
from utils.checkpoint import find_checkpoint, write_checkpoint_dir

SRC = Path(__file__).resolve().parents[1] / "src"
TINY = ["test_interval=200", "test_nepisode=4", "batch_size_run=4", "train_every=50", "batch_size=4",
        "buffer_size=40", "log_interval=200", "runner_log_interval=100", "learner_log_interval=100",
        "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "use_tensorboard=False",
        "save_model_interval=400", "keep_checkpoints=0", "torch_threads=1"]


def metrics_of(results: Path) -> list[dict]:
    """Each sacred run's metrics.json without its wall-clock ``timestamps``: {key: {steps, values}}."""
    runs = sorted((p for p in (results / "sacred").glob("*/*/*") if p.name.isdigit()), key=lambda p: int(p.name))
    return [{key: {"steps": record["steps"], "values": record["values"]}
             for key, record in json.loads((run / "metrics.json").read_text()).items()}
            for run in runs if (run / "metrics.json").is_file()]


def after(metrics: dict, step: int) -> dict:
    """Every metric's (steps, values) strictly after env step ``step``."""
    out = {}
    for key, record in metrics.items():
        pairs = [(s, v) for s, v in zip(record["steps"], record["values"]) if s > step]
        if pairs:
            out[key] = pairs
    return out


TIMINGS = ("env_steps_per_s", "collect_seconds", "train_seconds")


def without_timings(metrics: dict) -> dict:
    """``metrics`` less the wall-clock series, which no two runs share."""
    return {key: value for key, value in metrics.items() if key not in TIMINGS}


def assert_resume_is_bit_for_bit(main, args: list[str], tmp_path: Path) -> None:
    """``args`` (which checkpoint at 300) run straight to t_max 900, and to 450 then resumed to
    900 from its run directory: after the checkpoint resumed from, every metric is identical."""
    assert main([*args, "t_max=900", f"local_results_path={tmp_path / 'straight'}"]) == 0
    (straight,) = metrics_of(tmp_path / "straight")
    short = tmp_path / "short"
    assert main([*args, "t_max=450", f"local_results_path={short}"]) == 0
    models = next(p for p in (short / "models").iterdir() if p.is_dir())
    assert main([*args, "t_max=900", f"local_results_path={short}", f"resume={models}"]) == 0
    step = max(int(p.name) for p in models.iterdir() if p.name.isdigit() and int(p.name) < 900)
    assert after(without_timings(metrics_of(short)[-1]), step) == after(without_timings(straight), step)
    assert after(straight, step)["loss"]


@pytest.mark.slow
@pytest.mark.parametrize("alg,env", [("qmix", "mpe_spread"), ("diomix", "smax_3m")])
def test_same_seed_gives_identical_metrics(tmp_path, alg, env):
    for name in ("a", "b"):
        assert main([f"--config={alg}", f"--env-config={env}", "with", *TINY, "t_max=600", "seed=3",
                     f"local_results_path={tmp_path / name}"]) == 0
    (first,), (second,) = metrics_of(tmp_path / "a"), metrics_of(tmp_path / "b")
    assert first == second
    assert "loss" in first and len(first["test_return_mean"]["values"]) >= 3


@pytest.mark.slow
def test_resume_after_sigkill_continues_bit_for_bit(tmp_path):
    args = ["--config=qmix", "--env-config=mpe_spread", "with", *TINY, "t_max=2000", "seed=5"]
    assert main([*args, f"local_results_path={tmp_path / 'a'}"]) == 0
    (straight,) = metrics_of(tmp_path / "a")

    results_b = tmp_path / "b"
    proc = subprocess.Popen([sys.executable, str(SRC / "main.py"), *args, f"local_results_path={results_b}"],
                            cwd=SRC.parent, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    checkpoint = None
    while time.time() < deadline and checkpoint is None:
        done = sorted(int(p.name) for p in results_b.glob("models/*/*") if p.name.isdigit())
        mid = [s for s in done if s >= 800]
        if mid:
            checkpoint = next(results_b.glob(f"models/*/{mid[0]}"))
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert checkpoint is not None, "run B never wrote a checkpoint"
    run_b = json.loads(next(results_b.glob("sacred/*/*/1/run.json")).read_text())
    assert run_b["status"] in ("RUNNING", "COMPLETED")

    assert main([*args, f"local_results_path={results_b}", f"resume={checkpoint}"]) == 0
    resumed = metrics_of(results_b)[-1]
    step = int(checkpoint.name)
    assert after(resumed, step) == after(straight, step)
    assert after(straight, step)["test_return_mean"]


def test_killed_checkpoint_write_leaves_the_previous_one(tmp_path):
    models = tmp_path / "models" / "run"

    def good(directory: Path) -> None:
        (directory / "learner.pt").write_bytes(b"complete")

    def killed(directory: Path) -> None:
        (directory / "learner.pt").write_bytes(b"parti")
        raise KeyboardInterrupt  # the process dies here, mid-write

    write_checkpoint_dir(models, 100, good, keep=3)
    with pytest.raises(KeyboardInterrupt):
        write_checkpoint_dir(models, 200, killed, keep=3)
    assert find_checkpoint(models) == models / "100"
    assert (models / "100" / "learner.pt").read_bytes() == b"complete"
    assert not (models / "200").exists()


def test_sigkill_during_a_checkpoint_write_leaves_the_previous_one(tmp_path):
    models = tmp_path / "models" / "run"
    write_checkpoint_dir(models, 100, lambda d: (d / "learner.pt").write_bytes(b"complete"), keep=3)
    sigkill_mid_checkpoint(models, 200, tmp_path)
    assert (models / ".200.tmp").is_dir() and not (models / "200").exists()
    assert find_checkpoint(models) == models / "100"
    assert (models / "100" / "learner.pt").read_bytes() == b"complete"


def test_keep_newest_checkpoints(tmp_path):
    for t in (10, 20, 30, 40):
        write_checkpoint_dir(tmp_path, t, lambda d: (d / "learner.pt").write_bytes(b"x"), keep=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["30", "40"]


def test_rotation_counts_and_deletes_only_complete_checkpoints(tmp_path):
    from utils.checkpoint import complete_steps

    def write(directory: Path) -> None:
        (directory / "learner.pt").write_bytes(b"complete")

    def incomplete(step: int) -> None:  # a step folder without its manifest (damaged, hand-made, pre-checksums)
        (tmp_path / str(step)).mkdir()
        (tmp_path / str(step) / "learner.pt").write_bytes(b"parti")

    for t in (10, 20):
        write_checkpoint_dir(tmp_path, t, write, keep=2)
    incomplete(30)
    incomplete(40)
    write_checkpoint_dir(tmp_path, 50, write, keep=2)
    # the newest two complete ones are kept; the incomplete newer folders neither count nor go
    assert complete_steps(tmp_path) == [20, 50]
    assert sorted(int(p.name) for p in tmp_path.iterdir()) == [20, 30, 40, 50]
    assert (tmp_path / "40" / "learner.pt").read_bytes() == b"parti"

    incomplete(70)
    write_checkpoint_dir(tmp_path, 60, write, keep=1)  # an incomplete folder newer than the one written
    assert complete_steps(tmp_path) == [60] and find_checkpoint(tmp_path) == tmp_path / "60"


@pytest.mark.slow
def test_checkpoint_bad_inputs(tmp_path, capsys):
    results = tmp_path / "results"
    base = ["--config=qmix", "--env-config=mpe_spread", "with", *TINY, f"local_results_path={results}"]
    assert main([*base, "t_max=400"]) == 0
    models = next((results / "models").iterdir())
    final = find_checkpoint(models)
    capsys.readouterr()

    assert main([*base, "t_max=400", f"resume={models}"]) == 2
    assert "the run is finished" in capsys.readouterr().err

    assert main([*base, "t_max=800", "lr=0.5", f"resume={models}"]) == 2
    assert "'lr' (0.001 in the checkpoint, 0.5 now)" in capsys.readouterr().err

    runs_before = sorted((results / "sacred").glob("*/*/*"))
    assert main([*base, "t_max=400", "rnn_hidden_dim=32", "evaluate=True", f"checkpoint_path={models}"]) == 2
    assert "tensor 'agent.fc1.weight' has shape (16, " in capsys.readouterr().err
    assert sorted((results / "sacred").glob("*/*/*")) == runs_before

    learner_file = final / "learner.pt"
    learner_file.write_bytes(learner_file.read_bytes()[:200])
    for key in ("resume", "checkpoint_path"):
        assert main([*base, "t_max=800", f"{key}={models}"]) == 2
        err = capsys.readouterr().err
        assert f"checkpoint file {learner_file} is corrupt" in err
    assert sorted((results / "sacred").glob("*/*/*")) == runs_before


def test_nonfinite_loss_stops_or_skips(tmp_path):
    from learners.utils import NonFiniteLossError, check_update
    from tests_support import make_args

    args = make_args()
    with pytest.raises(NonFiniteLossError, match="loss term 'loss_omega' is not finite at t_env 7"):
        check_update({"loss": torch.tensor(1.0), "loss_omega": torch.tensor(float("nan"))}, 0.0, 7, args)
    assert check_update({"loss": torch.tensor(float("inf"))}, 0.0, 7, make_args(skip_nonfinite_updates=True)) is False
    assert check_update({"loss": torch.tensor(1.0)}, 1e9, 7, args) is True


def test_nonfinite_observation_is_an_error():
    import numpy as np

    from runners.episode_runner import check_finite

    obs = np.zeros((2, 3, 4))
    obs[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="env 1, agent 2: non-finite observation at step 5"):
        check_finite(obs, np.zeros((2, 6)), 5)


def test_unknown_env_map_or_alg_exits_before_anything_runs(tmp_path, capsys):
    results = tmp_path / "results"
    base = ["with", f"local_results_path={results}"]
    assert main(["--config=qmix", "--env-config=smax_3m", *base, "env=smaxx"]) == 2
    err = capsys.readouterr().err
    assert "config key 'env': unknown value 'smaxx' (valid: " in err and "mpe_spread" in err and "smax)" in err
    assert main(["--config=qmix", "--env-config=smax_3m", *base, "env_args.map_name=3mm"]) == 2
    err = capsys.readouterr().err
    assert "3mm" in err and "27m_vs_30m" in err
    assert main(["--config=qmxi", "--env-config=smax_3m", *base]) == 2
    assert "algs/qmxi.yaml" in capsys.readouterr().err
    assert not results.exists()
