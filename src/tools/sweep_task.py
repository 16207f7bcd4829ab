"""Where a sweep's run lives on disk, and the body of the Ray task that runs it.

Each spec of a sweep has a fixed token (``run_token``), so its checkpoints are always under
``<local_results_path>/models/<token>/`` and a rerun of the sweep, a retry after a crash, a
preemption (exit 75) or a lost node, resumes it from its newest complete checkpoint before
``t_max`` (``resume_point``). The token carries a digest of the run's config, every key but the
ones a resume may change, so a checkpoint found there is always one its spec can resume.

A task first takes the spec's *claim*, a run lock (utils/run_lock.py) on
``<local_results_path>/sweep_logs/claims/<key>/``, and holds it while its run lives: a second
sweep of the same grid finds it taken and leaves the spec alone; the kernel drops it when the
task's process dies, also by SIGKILL or with its node. Under the claim the task looks once more
for a completed record (another sweep may have finished the spec since this one planned), then
runs ``python src/main.py ... [resume=CHECKPOINT]`` in a subprocess that dies with the task.

Everything ``run_job`` gets and returns is plain data: Ray unpickles a task's arguments before
the task can put ``src/`` on the worker's path.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from utils.checkpoint import checkpoint_steps, incomplete_reason
from utils.config import RESUME_OVERRIDABLE
from utils.run_lock import LOCK_FILE, RunLockedError, holder_error, run_lock
from utils.sweep_env import NODE_ID_VAR, NODE_IP_VAR, TOKEN_VAR

MAIN = Path(__file__).resolve().parents[1] / "main.py"
PR_SET_PDEATHSIG = 1
LOCK_WAIT_S = 60.0
# Outcomes of a task besides an exit status: the spec was done or taken by someone else.
COMPLETED_ELSEWHERE = "completed elsewhere"
CLAIMED_ELSEWHERE = "running elsewhere"


def run_token(alg: str, env: str, seed: int, config: dict[str, Any]) -> str:
    """``<alg>_<env>_seed<S>_<12 hex>``: the digest covers the config less the keys a resume may
    change (utils.config.RESUME_OVERRIDABLE) and ``local_results_path`` (the token lives in it)."""
    identity = {k: v for k, v in config.items() if k not in RESUME_OVERRIDABLE and k != "local_results_path"}
    digest = hashlib.sha1(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return f"{alg}_{env}_seed{seed}_{digest}"


def models_dir(config: dict[str, Any], token: str) -> Path:
    """``<local_results_path>/models/<token>`` (absolute)."""
    return (Path(config["local_results_path"]) / "models" / token).resolve()


def claim_dir(config: dict[str, Any], key: str) -> Path:
    """The folder whose run lock is the claim of spec ``key``."""
    return (Path(config["local_results_path"]) / "sweep_logs" / "claims" / key).resolve()


def lock_holder(directory: Path) -> str | None:
    """The error naming the holder when someone holds the run lock of ``directory`` (a claim, or
    a run's models folder), else None (creates nothing)."""
    err = holder_error(directory)
    return str(err) if err is not None else None


def resume_point(directory: Path, t_max: int) -> Path | None:
    """The newest complete checkpoint in ``directory`` before ``t_max`` (None: start afresh).

    One at ``t_max`` is skipped: a run killed after its final save but before its final test
    cannot be resumed (main.py refuses a finished checkpoint), so it continues from the one
    before, and the resumed run moves the later steps aside (runs/checkpoints.py
    ``supersede_newer_checkpoints``) before it writes its own."""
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
    from tools.sweep_plan import configs_agree, records_with_status  # sweep_plan imports this module

    config = job["config"]
    try:
        with run_lock(claim_dir(config, job["key"])):
            results = Path(config["local_results_path"])
            for run_dir, recorded, _ in records_with_status(results, "COMPLETED"):
                if configs_agree(config, recorded):
                    return {"outcome": COMPLETED_ELSEWHERE, "detail": str(run_dir)}
            models = models_dir(config, job["token"])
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
