"""The body of the Ray task that runs one spec of a sweep.

Each spec of a sweep has a fixed token (sweeps/plan.py ``spec_token``), so its checkpoints are
always under ``<local_results_path>/models/<token>/`` and a rerun of the sweep, a retry after a
crash, a preemption (exit 75) or a lost node, resumes it from its newest complete checkpoint
before ``t_max`` (``resume_point``).

A task first takes the spec's *claim*, a run lock (runs/lock.py) on
``<local_results_path>/sweep_logs/claims/<key>/`` (runs/layout.py), and holds it while its run
lives: a second sweep of the same grid finds it taken and leaves the spec alone; the kernel drops
it when the task's process dies, also by SIGKILL or with its node. Under the claim the task looks once more
for a completed record (another sweep may have finished the spec since this one planned), then
runs ``python src/main.py ... [resume=CHECKPOINT]`` in a subprocess that dies with the task.

Everything ``run_job`` gets and returns is plain data: Ray unpickles a task's arguments before
the task can make ``src/`` importable on the worker (src/bootstrap.py).
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from runs.layout import ResultsFolder
from runs.lock import LOCK_FILE, RunLockedError, run_lock
from sweeps.env import NODE_ID_VAR, NODE_IP_VAR, TOKEN_VAR
from sweeps.plan import configs_agree, records_with_status
from utils.checkpoint import checkpoint_steps, incomplete_reason

MAIN = Path(__file__).resolve().parents[1] / "main.py"
PR_SET_PDEATHSIG = 1
LOCK_WAIT_S = 60.0
# Outcomes of a task besides an exit status: the spec was done or taken by someone else.
COMPLETED_ELSEWHERE = "completed elsewhere"
CLAIMED_ELSEWHERE = "running elsewhere"


def resume_point(directory: Path, t_max: int) -> Path | None:
    """The newest complete checkpoint in ``directory`` before ``t_max`` (None: start afresh), as an
    absolute path: it becomes the ``resume=`` argument of a run started in the sweep's directory.

    One at ``t_max`` is skipped: a run killed after its final save but before its final test
    cannot be resumed (main.py refuses a finished checkpoint), so it continues from the one
    before, and the resumed run moves the later steps aside (runs/checkpoints.py
    ``supersede_newer_checkpoints``) before it writes its own."""
    directory = directory.resolve()
    if not directory.is_dir():
        return None
    for step in reversed(checkpoint_steps(directory)):
        if step < t_max and not incomplete_reason(directory / str(step)):
            return directory / str(step)
    return None


def wait_for_run_lock(directory: Path, timeout_s: float = LOCK_WAIT_S) -> None:
    """Wait until no process holds the run lock of ``directory``: a try lost with its worker
    leaves its run dying for a moment (SIGKILLed with its parent), and a resume that met its
    lock would be refused. Past ``timeout_s`` main.py's own refusal names the holder."""
    deadline = time.monotonic() + timeout_s
    while (directory / LOCK_FILE).exists() and time.monotonic() < deadline:
        try:
            with run_lock(directory):
                return
        except RunLockedError:
            time.sleep(0.5)


def kill_with_parent() -> None:
    """In the child, before exec: the kernel SIGKILLs it when the task that started it dies, so
    a killed sweep or a lost node never leaves a run training (and holding its run lock) unseen."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")


def ray_node() -> dict[str, str]:
    """The id and IP of the Ray node this task runs on ({} outside Ray)."""
    try:
        import ray
    except ImportError:
        return {}
    if not ray.is_initialized():
        return {}
    return {"node_id": ray.get_runtime_context().get_node_id(), "node_ip": ray.util.get_node_ip_address()}


def launch(argv: list[str], cwd: str, log_path: Path, env: dict[str, str]) -> int:
    """One ``python src/main.py`` run, its output appended to ``log_path``; its exit status."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
        log.write(f"$ python {MAIN} {' '.join(argv)}\n")
        log.flush()
        return subprocess.run([sys.executable, str(MAIN), *argv], cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                              env=env, preexec_fn=kill_with_parent).returncode


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """The Ray task of one spec. ``job``: key, argv, cwd, log, token and the expected ``config``.

    Returns ``{"outcome": CLAIMED_ELSEWHERE | COMPLETED_ELSEWHERE, "detail": ...}`` when the spec
    is not run, else ``{"code": exit status, "resumed_from": step or None, "node_id", "node_ip"}``."""
    config = job["config"]
    results = ResultsFolder(config["local_results_path"])
    try:
        with run_lock(results.claim_dir(job["key"])):
            for run_dir, recorded, _ in records_with_status(results.root, "COMPLETED"):
                if configs_agree(config, recorded):
                    return {"outcome": COMPLETED_ELSEWHERE, "detail": str(run_dir)}
            models = results.models_dir(job["token"])
            wait_for_run_lock(models)
            resume = resume_point(models, config["t_max"])
            argv = [*job["argv"], f"resume={resume}"] if resume else list(job["argv"])
            node = ray_node()
            env = {**os.environ, TOKEN_VAR: job["token"], NODE_ID_VAR: node.get("node_id", ""),
                   NODE_IP_VAR: node.get("node_ip", "")}
            code = launch(argv, job["cwd"], Path(job["log"]), env)
            return {"code": code, "resumed_from": int(resume.name) if resume else None, **node}
    except RunLockedError as err:
        return {"outcome": CLAIMED_ELSEWHERE, "detail": f"claimed by another sweep: {err}"}
