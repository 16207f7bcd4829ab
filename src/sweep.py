"""Run a grid of training runs on Ray (``pip install -e .[sweep]`` or ``pip install ray``).

    python src/sweep.py --config=diomix,qmix --env-config=smax_3m,smax_2s3z --seeds=0-9 with t_max=2000000
    python src/sweep.py --grid-file=GRID.yaml [--grid beta_lambda=0,0.01] [with key=value ...]

The grid is algs x env configs x seeds x every combination of the ``--grid`` values (or the grid
file's ``grid:``), with the ``with`` overrides (after the grid file's ``overrides:``) on every
run. Each run is ``python src/main.py --config=ALG --env-config=ENV with seed=S ...`` in a
subprocess of a Ray task, so it is an ordinary sacred run with its own record, and a crash, an
OOM kill or a leaked global of one run cannot take the others down. Its console output goes to
``<local_results_path>/sweep_logs/<run key>.log``.

Ray starts locally on all cores (``ray.init()``) unless ``--address=auto|ray://host:port`` names
a cluster, whose nodes must see this checkout and the results folder at the same paths. A run
reserves ``--cpus-per-run`` CPUs (also its ``torch_threads`` unless overridden) and
``--gpus-per-run`` GPUs, and checkpoints every SAVE_INTERVAL env steps unless
``save_model_interval`` is given. Runs whose completed record already exists are skipped (as are
the runs of a ``--archive`` file: runs/archive.py; a COMPLETED record whose config names no
run is listed on stderr as corrupt and skips nothing), and so are runs another sweep or a live run by hand is running (``sweeps/plan.py``); every other
run continues from the newest complete checkpoint of its fixed token, if it has one
(``sweeps/task.py``), so rerunning an interrupted sweep loses at most one checkpoint
interval per run. A failed try, a preempted one (exit 75) or one lost with its node is retried,
also by resuming, up to ``--max-retries`` times (config errors, exit status 2, are not retried),
and the failures are listed at the end.
Exit status: 0 when every run completed, 1 when some failed, 2 for a bad sweep, 130 on Ctrl-C.
"""
from __future__ import annotations

import argparse
import math
import os
import runpy
import sys
import time
from pathlib import Path
from typing import Any

from runs.archive import ArchiveError, read_archive
from runs.layout import ResultsFolder
from runs.preemption import EXIT_PREEMPTED
from sweeps.plan import (Grid, RetryBook, RunSpec, SweepError, corrupt_records, expected_config, find_archived,
                         find_completed, find_running, load_grid_file, parse_override_items, parse_seeds, spec_token)
from sweeps.task import CLAIMED_ELSEWHERE, resume_point
from utils.config import ConfigError

BOOTSTRAP = Path(__file__).resolve().parent / "bootstrap.py"
PROGRESS_EVERY_S = 30.0
CONFIG_ERROR = 2
# Env steps between a sweep run's checkpoints: the largest full-buffer checkpoint we measured
# (smax_5m_vs_6m, 1.3 GB, 37 s on a loaded 2-core machine running 838 env steps/s) costs 4 % of
# the wall time at this interval (docs/reproduce.md, "Interrupted sweeps"). Two are kept, so a
# run killed after its final save still has one before t_max to resume from.
SAVE_INTERVAL = 750_000
KEEP_CHECKPOINTS = 2
# The most runs one sweep plans: planning builds and checks each run's config (about a
# millisecond each) and a larger grid is far more than any figure needs; split it instead.
MAX_RUNS = 10_000


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """Split off the ``with`` overrides, then parse the sweep's own flags."""
    overrides: list[str] = []
    if "with" in argv:
        cut = argv.index("with")
        argv, overrides = argv[:cut], argv[cut + 1:]
    parser = argparse.ArgumentParser(prog="sweep.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="", help="comma-separated alg configs (config/algs/*.yaml)")
    parser.add_argument("--env-config", default="", help="comma-separated env configs (config/envs/*.yaml)")
    parser.add_argument("--seeds", default="", help='e.g. "0-9" or "0,3,5-7" (default 0, or the grid file\'s)')
    parser.add_argument("--grid-file", type=Path, help="YAML: algs, envs, seeds, overrides, grid")
    parser.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                        help="sweep KEY over the comma-separated values (YAML each); repeatable")
    parser.add_argument("--address", default=None, help="auto or ray://host:port (default: a local Ray on all cores)")
    parser.add_argument("--cpus-per-run", type=float, default=1.0)
    parser.add_argument("--gpus-per-run", type=float, default=0.0)
    parser.add_argument("--max-retries", type=int, default=2)
    parser.add_argument("--dry-run", action="store_true", help="print the runs to do and the runs to skip, run nothing")
    parser.add_argument("--archive", type=Path, default=None,
                        help="a run archive (collect.py --archive) whose runs count as completed")
    args = parser.parse_args(argv)
    check_args(args)
    return args, overrides


def check_args(args: argparse.Namespace) -> None:
    """Refuse resources and retries no run can use: --cpus-per-run must be > 0 (Ray would pack
    unboundedly many runs onto a CPU), --gpus-per-run >= 0, both finite, --max-retries >= 0."""
    if not (math.isfinite(args.cpus_per_run) and args.cpus_per_run > 0):
        raise SweepError(f"--cpus-per-run={args.cpus_per_run:g}: must be a finite number > 0")
    if not (math.isfinite(args.gpus_per_run) and args.gpus_per_run >= 0):
        raise SweepError(f"--gpus-per-run={args.gpus_per_run:g}: must be a finite number >= 0")
    if args.max_retries < 0:
        raise SweepError(f"--max-retries={args.max_retries}: must be >= 0 (0: never retry)")


def grid_runs(grid: Grid) -> int:
    """How many runs ``grid`` expands to, without expanding it."""
    return math.prod((len(grid.algs), len(grid.envs), len(grid.seeds), *(len(v) for v in grid.grid.values())))


def build_grid(args: argparse.Namespace, overrides: list[str]) -> Grid:
    """The grid file (if any), with the command line's algs, envs, seeds, grid and overrides on top."""
    grid = load_grid_file(args.grid_file) if args.grid_file else Grid([], [], [0])
    if args.config:
        grid.algs = args.config.split(",")
    if args.env_config:
        grid.envs = args.env_config.split(",")
    if args.seeds:
        grid.seeds = parse_seeds(args.seeds)
    for item in args.grid:
        key, sep, values = item.partition("=")
        if not sep or not values:
            raise SweepError(f"--grid '{item}' is not of the form KEY=V1,V2")
        grid.grid[key] = [parse_override_items([f"{key}={v}"])[key] for v in values.split(",")]
    grid.overrides.update(parse_override_items(overrides))
    return grid


def with_execution_defaults(spec: RunSpec, cpus_per_run: float) -> RunSpec:
    """Give a run as many torch threads as it reserves CPUs (more would oversubscribe cores shared
    by several runs), SAVE_INTERVAL and KEEP_CHECKPOINTS, unless the sweep says otherwise."""
    defaults = {"torch_threads": max(1, int(cpus_per_run)), "save_model_interval": SAVE_INTERVAL,
                "keep_checkpoints": KEEP_CHECKPOINTS}
    overrides = {**defaults, **dict(spec.overrides)}
    return RunSpec(spec.alg, spec.env, spec.seed, tuple(sorted(overrides.items())), spec.tags)


def remote_job(bootstrap: str, job: dict[str, Any]) -> dict[str, Any]:
    """Body of a Ray task, shipped by value: make ``src/`` (the same path on every node) importable
    on the worker (``bootstrap``: src/bootstrap.py), then run the spec (sweeps.task.run_job)."""
    runpy.run_path(bootstrap)
    from sweeps.task import run_job  # importable only once the bootstrap ran

    return run_job(job)


def job_of(spec: RunSpec, config: dict[str, Any]) -> dict[str, Any]:
    """What the task of ``spec`` needs, as plain data, with the results folder made absolute
    (a Ray worker's working directory is not this one)."""
    config = {**config, "local_results_path": str(Path(config["local_results_path"]).resolve())}
    log = ResultsFolder(config["local_results_path"]).sweep_log(spec.key)
    return {"key": spec.key, "argv": spec.argv(), "cwd": os.getcwd(), "log": str(log), "config": config,
            "token": spec_token(spec, config)}


def log_tail(path: Path, lines: int = 3) -> str:
    """The last lines a run printed (not the command lines the task wrote), joined by " | "."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return " | ".join([line for line in text.strip().splitlines() if not line.startswith("$ ")][-lines:])


def plan(args: argparse.Namespace, overrides: list[str]) -> tuple[list[RunSpec], dict[str, dict[str, Any]],
                                                                  dict[str, str], dict[str, str], dict[Path, str]]:
    """(specs, expected config per key, where each completed spec's run is (its record's dir, or
    the archive and the run's id), why each spec that runs elsewhere is taken, why each corrupt
    COMPLETED record in the specs' results folders counts for none); raises
    SweepError/ConfigError/ArchiveError."""
    grid = build_grid(args, overrides)
    if grid_runs(grid) > MAX_RUNS:
        raise SweepError(f"the grid has {grid_runs(grid)} runs ({len(grid.algs)} algs x {len(grid.envs)} env configs x "
                         f"{len(grid.seeds)} seeds x the --grid values), more than MAX_RUNS {MAX_RUNS}: "
                         f"split it into smaller sweeps")
    specs = [with_execution_defaults(s, args.cpus_per_run) for s in grid.expand()]
    configs = {}
    for spec in specs:
        try:
            configs[spec.key] = expected_config(spec)
        except ConfigError as err:
            raise ConfigError(f"{spec.label()}: {err}") from None
    completed = {key: str(run_dir) for key, run_dir in find_completed(specs, configs).items()}
    if args.archive:
        archived = find_archived([s for s in specs if s.key not in completed], configs, read_archive(args.archive))
        completed.update({key: f"in {args.archive} ({run})" for key, run in archived.items()})
    running = {k: v for k, v in find_running(specs, configs).items() if k not in completed}
    roots = {Path(c["local_results_path"]).resolve() for c in configs.values()}
    corrupt = {run_dir: why for root in sorted(roots) for run_dir, why in corrupt_records(root).items()}
    return specs, configs, completed, running, corrupt


def drive(book: RetryBook, configs: dict[str, dict[str, Any]], args: argparse.Namespace) -> None:
    """Keep as many runs in flight as the cluster's CPUs/GPUs fit, until the book is finished."""
    import ray

    # Ship the task's code by value: Ray workers cannot import this module (src/ is not importable
    # there until remote_job runs the bootstrap).
    module = sys.modules[remote_job.__module__]
    if module.__name__ != "__main__":
        ray.cloudpickle.register_pickle_by_value(module)
    # max_retries=0: the book retries, so that a retry resumes and counts against --max-retries.
    remote = ray.remote(remote_job).options(num_cpus=args.cpus_per_run, num_gpus=args.gpus_per_run, max_retries=0)
    in_flight: dict[Any, str] = {}
    try:
        loop(book, configs, args, remote, in_flight)
    except KeyboardInterrupt:
        # Ray kills the child processes of a cancelled worker, so no run trains on unseen; their
        # sacred records stay RUNNING (never COMPLETED), so a rerun of the sweep redoes them.
        for ref in in_flight:
            ray.cancel(ref, force=True)
        raise


def loop(book: RetryBook, configs: dict[str, dict[str, Any]], args: argparse.Namespace, remote: Any,
         in_flight: dict[Any, str]) -> None:
    """Start runs while slots are free, book each one that ends, print progress."""
    import ray

    last_report = time.time()
    while not book.finished:
        parallel = slots(ray.cluster_resources(), args.cpus_per_run, args.gpus_per_run)
        while len(in_flight) < parallel and (spec := book.start_next()) is not None:
            in_flight[remote.remote(str(BOOTSTRAP), job_of(spec, configs[spec.key]))] = spec.key
            print(f"[sweep] start {spec.label()} (try {book.attempts[spec.key].tries}, key {spec.key})", flush=True)
        ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=PROGRESS_EVERY_S)
        for ref in ready:
            key = in_flight.pop(ref)
            report(book, key, ref, configs[key])
        if ready or time.time() - last_report >= PROGRESS_EVERY_S:
            last_report = time.time()
            print(f"[sweep] {book.progress(parallel)}", flush=True)


def report(book: RetryBook, key: str, ref: Any, config: dict[str, Any]) -> None:
    """Book the result of one finished task and say what happened."""
    import ray

    label = book.attempts[key].spec.label()
    log = ResultsFolder(config["local_results_path"]).sweep_log(key)
    try:
        result = ray.get(ref)
    except ray.exceptions.RayError as err:  # the worker or its node died: the run is resumed
        last_line = (str(err).strip().splitlines() or [""])[-1]
        result, error = {"code": None}, f"ray task failed: {type(err).__name__}: {last_line}"
    else:
        if "outcome" in result:
            book.skip(key)
            how = "already running elsewhere" if result["outcome"] == CLAIMED_ELSEWHERE else "completed elsewhere"
            print(f"[sweep] skip {label}: {how} ({result['detail']})", flush=True)
            return
        error = (f"preempted (exit status {EXIT_PREEMPTED}) after writing a checkpoint" if result["code"] == EXIT_PREEMPTED
                 else f"exit status {result['code']}: {log_tail(log)}")
    code = result["code"]
    where = f" on node {result['node_ip']}" if result.get("node_ip") else ""
    resumed = f", resumed from t_env {result['resumed_from']}" if result.get("resumed_from") is not None else ""
    if code == 0:
        book.succeed(key)
        print(f"[sweep] done {label}{where}{resumed}", flush=True)
        return
    again = book.fail(key, error, retryable=code != CONFIG_ERROR)
    note = " -> retrying (resumes from its newest checkpoint)" if again else \
        " (config error: not retried)" if code == CONFIG_ERROR else ""
    print(f"[sweep] FAILED {label}{where}{resumed}: {error}{note}", flush=True)


def dry_run_state(spec: RunSpec, config: dict[str, Any], completed: dict[str, str], running: dict[str, str]) -> str:
    """What the sweep would do with ``spec``: skip it (completed, running elsewhere), resume it
    from a step (and which checkpoint), or start it."""
    if spec.key in completed:
        return f"completed {completed[spec.key]}"
    if spec.key in running:
        return f"running elsewhere {running[spec.key]}"
    resume = resume_point(ResultsFolder(config["local_results_path"]).models_dir(spec_token(spec, config)),
                          config["t_max"])
    return f"to run: resume from t_env {resume.name} ({resume})" if resume else "to run from scratch"


def slots(resources: dict[str, float], cpus: float, gpus: float) -> int:
    """Runs the cluster fits at once, by CPUs and (when runs take GPUs) by GPUs."""
    fits = [resources.get("CPU", 1.0) / cpus] if cpus > 0 else []
    if gpus > 0:
        fits.append(resources.get("GPU", 0.0) / gpus)
    return max(1, int(min(fits))) if fits else 1


def main(argv: list[str]) -> int:
    """Plan the sweep, skip what completed, run the rest on Ray; returns the exit status."""
    try:
        args, overrides = parse_args(argv)
        specs, configs, completed, running, corrupt = plan(args, overrides)
    except (SweepError, ConfigError, ArchiveError) as err:
        print(f"sweep error: {err}", file=sys.stderr)
        return 2
    book = RetryBook(specs, args.max_retries, skipped=[*completed, *running])
    print(f"[sweep] {len(specs)} runs, {len(completed)} already completed, {len(running)} running elsewhere, "
          f"{len(book.pending)} to run", flush=True)
    for why in corrupt.values():
        print(f"[sweep] not counted: corrupt {why}: a COMPLETED record that is no spec's run", file=sys.stderr,
              flush=True)
    if args.dry_run:
        for spec in specs:
            print(f"  {spec.key}  {spec.label()}: {dry_run_state(spec, configs[spec.key], completed, running)}")
        return 0
    if book.pending:
        import ray

        if not ray.is_initialized():  # else a caller (a test, a notebook) started Ray its own way
            if args.address:
                ray.init(address=args.address)
            else:
                ray.init(include_dashboard=False)  # a local Ray on all cores; nobody reads its dashboard
        try:
            drive(book, configs, args)
        except KeyboardInterrupt:
            print(f"[sweep] interrupted: {book.progress(0)}; rerun the same command to continue", file=sys.stderr)
            return 130
    print(f"[sweep] finished: {len(book.done)} done, {len(book.failed)} failed, "
          f"{len(book.skipped)} skipped (completed or running elsewhere); logs in <local_results_path>/sweep_logs/")
    for key in book.failed:
        attempt = book.attempts[key]
        print(f"  failed after {attempt.tries} tries: {attempt.spec.label()} (key {key}): {attempt.error}")
    return 1 if book.failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
