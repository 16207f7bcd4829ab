"""Interrupted sweeps: a sweep SIGKILLed as a whole process group, then rerun, resumes its run
from the newest complete checkpoint and ends bit-identical to a run never interrupted; two
sweeps of one grid never run a spec twice."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

pytest.importorskip("ray")

from main import main as train_main  # noqa: E402
from runs.lock import RunLockedError, run_lock  # noqa: E402
from sweep import main as sweep_main  # noqa: E402
from test_lifecycle import TINY, after, metrics_of  # noqa: E402

SWEEP = Path(__file__).resolve().parents[2] / "src" / "sweep.py"
RUN = ["--config=qmix", "--env-config=mpe_spread"]
SETTINGS = [*TINY, "t_max=4000", "save_model_interval=400"]


def sweep_argv(results: Path, *flags: str, seeds: str = "5") -> list[str]:
    return [*RUN, f"--seeds={seeds}", "--max-retries=0", *flags, "with", *SETTINGS, f"local_results_path={results}"]


def start_sweep(results: Path, seeds: str = "5", out=subprocess.DEVNULL) -> subprocess.Popen:
    """``python src/sweep.py`` in its own session: its process group is the sweep, its Ray and its runs."""
    return subprocess.Popen([sys.executable, str(SWEEP), *sweep_argv(results, seeds=seeds)], cwd=SWEEP.parents[1],
                            stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def wait_for_checkpoint(results: Path, min_step: int, proc: subprocess.Popen, timeout_s: float = 300) -> Path:
    """The first complete checkpoint at or past ``min_step`` under ``results/models/`` (one being
    written is a ``.<step>.tmp`` folder until it is whole)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        for path in sorted(results.glob("models/*/[0-9]*/checksums.sha256")):
            if int(path.parent.name) >= min_step:
                return path.parent
        time.sleep(0.05)
    raise AssertionError(f"no checkpoint at t_env >= {min_step} under {results} (sweep exit {proc.poll()})")


def wait_unlocked(models: Path, timeout_s: float = 120) -> None:
    """Until nobody holds the run lock of ``models`` (the killed run's process is gone)."""
    deadline = time.time() + timeout_s
    while True:
        try:
            with run_lock(models):
                return
        except RunLockedError:
            if time.time() > deadline:
                raise
            time.sleep(0.1)


def tensors(path: Path) -> dict:
    """A checkpoint file's contents, flattened to {dotted key: value} for exact comparison."""
    flat = {}

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f"{prefix}.{key}", item)
        elif isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                walk(f"{prefix}.{i}", item)
        else:
            flat[prefix] = value

    walk("", torch.load(path, weights_only=True))
    return flat


def assert_same_checkpoint(a: Path, b: Path) -> None:
    for name in ("learner.pt", "state.pt"):
        first, second = tensors(a / name), tensors(b / name)
        assert first.keys() == second.keys(), name
        for key in first:
            same = torch.equal(first[key], second[key]) if isinstance(first[key], torch.Tensor) else first[key] == second[key]
            assert same, f"{name}: {key} differs"


@pytest.mark.slow
def test_a_sigkilled_sweep_resumes_its_run_bit_identical(tmp_path, capsys, local_ray):
    straight = tmp_path / "straight"
    assert train_main([*RUN, "with", *SETTINGS, "seed=5", f"local_results_path={straight}"]) == 0
    (straight_metrics,) = metrics_of(straight)

    results = tmp_path / "swept"
    proc = start_sweep(results)
    checkpoint = wait_for_checkpoint(results, 400, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    wait_unlocked(checkpoint.parent)  # the run died with its sweep: no orphan trains on
    for claim in (results / "sweep_logs" / "claims").iterdir():
        wait_unlocked(claim)  # and its Ray worker, which held the claim, is gone too
    killed = json.loads(next(results.glob("sacred/*/*/1/run.json")).read_text())
    assert killed["status"] == "RUNNING"  # fresh heartbeat, yet the rerun must not take it as live

    newest = max(int(p.parent.name) for p in checkpoint.parent.glob("[0-9]*/checksums.sha256"))
    assert newest < 4000, "the run finished before the kill: nothing left to resume"
    capsys.readouterr()
    assert sweep_main(sweep_argv(results, "--dry-run")) == 0
    assert f"to run: resume from t_env {newest} ({checkpoint.parent / str(newest)})" in capsys.readouterr().out

    assert sweep_main(sweep_argv(results)) == 0
    assert f"resumed from t_env {newest}" in capsys.readouterr().out
    resumed = metrics_of(results)[-1]
    assert after(resumed, newest) == after(straight_metrics, newest) and after(resumed, newest)["test_return_mean"]
    (straight_models,) = straight.glob("models/*")
    assert_same_checkpoint(straight_models / "4000", checkpoint.parent / "4000")
    info = json.loads(next(results.glob("sacred/*/*/2/info.json")).read_text())
    assert info["resumed_from"] == str(checkpoint.parent / str(newest)) and info["token"] == checkpoint.parent.name

    assert sweep_main(sweep_argv(results)) == 0  # the resumed record counts as the run it continues
    assert "1 runs, 1 already completed, 0 running elsewhere, 0 to run" in capsys.readouterr().out


@pytest.mark.slow
def test_a_preempted_run_is_retried_by_resuming(tmp_path, capsys, local_ray):
    results = tmp_path / "results"
    stopped: list[int] = []

    def preempt_at_first_checkpoint() -> None:  # what a scheduler does: SIGTERM to the run
        deadline = time.time() + 300
        while time.time() < deadline and not stopped:
            for lock in results.glob("models/*/.lock"):
                if any(lock.parent.glob("[0-9]*/checksums.sha256")) and (pid := lock.read_text().strip()):
                    os.kill(int(pid), signal.SIGTERM)
                    stopped.append(int(pid))
                    return
            time.sleep(0.05)

    watcher = threading.Thread(target=preempt_at_first_checkpoint)
    watcher.start()
    argv = sweep_argv(results)
    argv[argv.index("--max-retries=0")] = "--max-retries=1"
    assert sweep_main(argv) == 0
    watcher.join()
    out = capsys.readouterr().out
    assert stopped and "preempted (exit status 75) after writing a checkpoint -> retrying" in out
    (models,) = results.glob("models/*")
    first, second = (json.loads(p.read_text()) for p in sorted(results.glob("sacred/*/*/*/run.json")))
    assert first["status"] == "INTERRUPTED" and second["status"] == "COMPLETED"
    info = json.loads(next(results.glob("sacred/*/*/2/info.json")).read_text())
    step = int(Path(info["resumed_from"]).name)
    assert Path(info["resumed_from"]).parent == models and 0 < step < 4000
    assert f"resumed from t_env {step}" in out


@pytest.mark.slow
def test_two_sweeps_of_one_grid_run_each_spec_once(tmp_path):
    results = tmp_path / "results"
    logs = [open(tmp_path / f"sweep{i}.out", "w") for i in range(2)]
    sweeps = [start_sweep(results, seeds="0-1", out=log) for log in logs]
    try:
        assert [proc.wait(timeout=600) for proc in sweeps] == [0, 0]
    finally:
        for proc in sweeps:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        for log in logs:
            log.close()
    records = [json.loads(p.read_text()) for p in results.glob("sacred/*/*/*/run.json")]
    assert sorted(r["status"] for r in records) == ["COMPLETED", "COMPLETED"]  # two specs, one run each
    out = "".join((tmp_path / f"sweep{i}.out").read_text() for i in range(2))
    assert out.count("[sweep] done ") == 2
    assert out.count("running elsewhere (") + out.count("completed elsewhere (") + out.count(", 2 running elsewhere,") \
        + out.count(", 2 already completed,") >= 1
    for log in results.glob("sweep_logs/*.log"):
        assert log.read_text().count("$ python") == 1  # one run wrote each log
