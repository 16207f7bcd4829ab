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
``--gpus-per-run`` GPUs. A failed run is retried up to ``--max-retries`` times (config errors,
exit status 2, are not retried) and the failures are listed at the end. Runs whose completed
record already exists are skipped, and so are runs whose RUNNING record has a live heartbeat
(being run elsewhere); a RUNNING record without a heartbeat for 5 minutes is a dead run and is
redone (see ``tools/sweep_plan.py`` for how a record is matched).
Exit status: 0 when every run completed, 1 when some failed, 2 for a bad sweep, 130 on Ctrl-C.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tools.sweep_plan import (Grid, RetryBook, RunSpec, SweepError, expected_config, find_completed,
                              load_grid_file, parse_override_items, parse_seeds)
from utils.config import ConfigError

MAIN = Path(__file__).resolve().parent / "main.py"
PROGRESS_EVERY_S = 30.0
CONFIG_ERROR = 2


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
    return parser.parse_args(argv), overrides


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
    """Give a run as many torch threads as it reserves CPUs, unless the sweep says otherwise
    (the default of 2 threads would oversubscribe cores shared by several runs)."""
    keys = {k for k, _ in spec.overrides}
    if "torch_threads" in keys:
        return spec
    threads = max(1, int(cpus_per_run))
    return RunSpec(spec.alg, spec.env, spec.seed, tuple(sorted((*spec.overrides, ("torch_threads", threads)))), spec.tags)


def run_in_subprocess(argv: list[str], cwd: str, log_path: str) -> int:
    """Body of a Ray task: one ``python src/main.py`` run, its output appended to ``log_path``."""
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
        log.write(f"$ python {MAIN} {' '.join(argv)}\n")
        log.flush()
        return subprocess.run([sys.executable, str(MAIN), *argv], cwd=cwd, stdout=log, stderr=subprocess.STDOUT).returncode


def log_tail(path: Path, lines: int = 3) -> str:
    """The last lines a run printed (not the command lines the task wrote), joined by " | "."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return " | ".join([line for line in text.strip().splitlines() if not line.startswith("$ ")][-lines:])


def plan(args: argparse.Namespace, overrides: list[str]) -> tuple[list[RunSpec], dict[str, dict[str, Any]],
                                                                  dict[str, Path], dict[str, Path]]:
    """(specs, expected config per key, completed run dir per key, live running run dir per
    key); raises SweepError/ConfigError."""
    specs = [with_execution_defaults(s, args.cpus_per_run) for s in build_grid(args, overrides).expand()]
    configs = {}
    for spec in specs:
        try:
            configs[spec.key] = expected_config(spec)
        except ConfigError as err:
            raise ConfigError(f"{spec.label()}: {err}") from None
    completed = find_completed(specs, configs)
    running = {k: v for k, v in find_completed(specs, configs, status="RUNNING").items() if k not in completed}
    return specs, configs, completed, running


def drive(book: RetryBook, configs: dict[str, dict[str, Any]], args: argparse.Namespace) -> None:
    """Keep as many runs in flight as the cluster's CPUs/GPUs fit, until the book is finished."""
    import ray

    # Ship the task's code by value: Ray workers cannot import this module (src/ is not on
    # their path, and cluster nodes may not have it there either).
    module = sys.modules[run_in_subprocess.__module__]
    if module.__name__ != "__main__":
        ray.cloudpickle.register_pickle_by_value(module)
    remote = ray.remote(run_in_subprocess).options(num_cpus=args.cpus_per_run, num_gpus=args.gpus_per_run,
                                                    max_retries=0)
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
            log = Path(configs[spec.key]["local_results_path"]) / "sweep_logs" / f"{spec.key}.log"
            in_flight[remote.remote(spec.argv(), os.getcwd(), str(log.resolve()))] = spec.key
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
    log = Path(config["local_results_path"]) / "sweep_logs" / f"{key}.log"
    try:
        code = ray.get(ref)
    except ray.exceptions.RayError as err:
        last_line = (str(err).strip().splitlines() or [""])[-1]
        code, error = None, f"ray task failed: {type(err).__name__}: {last_line}"
    else:
        error = f"exit status {code}: {log_tail(log)}"
    if code == 0:
        book.succeed(key)
        print(f"[sweep] done {label}", flush=True)
        return
    again = book.fail(key, error, retryable=code != CONFIG_ERROR)
    note = " -> retrying" if again else " (config error: not retried)" if code == CONFIG_ERROR else ""
    print(f"[sweep] FAILED {label}: {error}{note}", flush=True)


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
        specs, configs, completed, running = plan(args, overrides)
    except (SweepError, ConfigError) as err:
        print(f"sweep error: {err}", file=sys.stderr)
        return 2
    book = RetryBook(specs, args.max_retries, skipped=[*completed, *running])
    print(f"[sweep] {len(specs)} runs, {len(completed)} already completed, {len(running)} running elsewhere, "
          f"{len(book.pending)} to run", flush=True)
    if args.dry_run:
        for spec in specs:
            state = (f"completed {completed[spec.key]}" if spec.key in completed else
                     f"running elsewhere {running[spec.key]}" if spec.key in running else "to run")
            print(f"  {spec.key}  {spec.label()}: {state}")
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
