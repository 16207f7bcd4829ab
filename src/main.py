"""Command line: ``python src/main.py --config=ALG --env-config=ENV [with key=value ...]``.

Merges config/default.yaml, config/envs/ENV.yaml, config/algs/ALG.yaml and the overrides,
validates the result (unknown keys, types, registry names, env_args) before anything runs,
then runs it as a sacred experiment observed at results/sacred/<env>/<alg>/<id>/.
"""
from __future__ import annotations

import json
import os
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from preflight import check_checkpoints, check_components, check_host, check_writable
from runs.checkpoints import takes_run_lock
from runs.layout import ResultsFolder
from runs.lock import RunLockedError, holder_error, run_lock
from runs.preemption import EXIT_PREEMPTED, Aborted, Preempted, StopRequest
from sweeps.env import CAPTURED, token_from_env
from utils.checkpoint import CheckpointError, find_checkpoint
from utils.cli import parse_argv
from utils.config import ConfigError, build_config
from utils.seeding import seed_everything

# Exit statuses (docs/lifecycle.md): 0 completed, 1 the run failed (sacred FAILED), 2 bad input
# (nothing written), EXIT_PREEMPTED (75) stopped by a signal after writing a checkpoint,
# 128 + N aborted by signal N without a checkpoint (a second signal, or one outside the training
# loop: 130 is Ctrl-C).
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def main(argv: list[str]) -> int:
    """Check the command line, its config and checkpoints, take the run's lock, then run it;
    returns the exit status. Every refusal comes before sacred's observer or TensorBoard writes."""
    config: dict[str, Any] = {}
    try:
        alg, env, overrides = parse_argv(argv)
        config = build_config(alg, env, overrides)
        check_host(config)  # use_cuda and torch_threads: the command line's, also when resuming
        check_components(config)
        config = check_checkpoints(config)
        check_writable(config)
        folder = folder_to_lock(config)
    except (ConfigError, CheckpointError) as err:
        # a checkpoint that vanished or changed under these checks was pruned or rewritten by the
        # run's live writer: name it, not the file it took away
        in_use = holder_of(config["resume"]) if isinstance(err, CheckpointError) and config.get("resume") else None
        print(f"config error: {in_use or err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with ExitStack() as stack:
        if folder is not None:
            try:  # before sacred starts: a refused second writer leaves no record, no event file
                stack.enter_context(run_lock(folder))
            except RunLockedError as err:
                print(f"config error: {err}", file=sys.stderr)
                return EXIT_BAD_INPUT
        return run_experiment(config)


def folder_to_lock(config: dict[str, Any]) -> Path | None:
    """The models/<token> folder whose lock the run takes before sacred starts, where it takes one
    (runs/checkpoints.takes_run_lock) and its token is known now: a resume's (the checkpoint's
    folder) or a sweep's (fixed). A fresh run's token is named after the sacred run id it is about
    to get, which no other process can hold, so run.py locks that one once sacred started."""
    if not takes_run_lock(config):
        return None
    try:
        token = find_checkpoint(config["resume"]).parent.name if config["resume"] else token_from_env()
    except ValueError as err:  # a malformed fixed token
        raise ConfigError(str(err)) from None
    return ResultsFolder(config["local_results_path"]).models_dir(token) if token else None


def holder_of(resume: str) -> RunLockedError | None:
    """The error naming the live writer of the run ``resume`` names (its models/<token> folder or
    a checkpoint in it; that checkpoint may be gone), None when no other process writes it."""
    path = Path(resume).absolute()
    return holder_error(path) or holder_error(path.parent)


def atomic_file_observer(directory: Path):
    """sacred's FileStorageObserver, writing each JSON record (run.json, metrics.json, ...) to a
    temporary file renamed over the old one: a full disk leaves the previous record whole,
    never one cut mid-write."""
    from sacred.observers import FileStorageObserver

    class AtomicFileStorageObserver(FileStorageObserver):
        def save_json(self, obj: Any, filename: str) -> None:
            from sacred.serializer import flatten

            target = Path(self.dir) / filename
            tmp = target.with_name(f".{filename}.tmp")
            try:
                tmp.write_text(json.dumps(flatten(obj), sort_keys=True, indent=2))
                os.replace(tmp, target)
            except OSError:
                tmp.unlink(missing_ok=True)
                raise

    return AtomicFileStorageObserver(str(directory))


def run_experiment(config: dict[str, Any]) -> int:
    """Run ``config`` as a sacred experiment; returns the exit status."""
    from sacred import SETTINGS, Experiment
    from sacred.utils import apply_backspaces_and_linefeeds

    from run import run

    SETTINGS.CAPTURE_MODE = "sys"
    SETTINGS.HOST_INFO.CAPTURED_ENV = sorted({*SETTINGS.HOST_INFO.CAPTURED_ENV, *CAPTURED})
    SETTINGS.CONFIG.READ_ONLY_CONFIG = False
    experiment = Experiment("diomix", save_git_info=False)
    experiment.captured_out_filter = apply_backspaces_and_linefeeds
    experiment.add_config(config)
    experiment.observers.append(atomic_file_observer(ResultsFolder(config["local_results_path"]).sacred_dir(config)))

    @experiment.main
    def sacred_main(_run):
        seed_everything(config["seed"])
        return run(_run, config)

    # run.train() makes the loop's own signals graceful; this request spans the reports below too,
    # so that a signal after a stop's checkpoint cannot turn its exit 75 into a KeyboardInterrupt
    with StopRequest(graceful=False):
        try:
            experiment.run()
        except Preempted as err:
            print(f"interrupted: {err}", file=sys.stderr)
            return EXIT_PREEMPTED
        except Aborted as err:
            print(f"interrupted: {err}", file=sys.stderr)
            return 128 + err.signum
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        except Exception as err:
            print(f"run failed: {type(err).__name__}: {err}", file=sys.stderr)
            return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
