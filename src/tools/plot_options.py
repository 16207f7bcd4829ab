"""Draw the paper's option figures from a trace CSV written by a test phase (controllers/option_analytics),
or from a trace archive's entry (utils/trace_archive.py, filled by tools/archive_traces.py).

    python src/tools/plot_options.py results/option_traces/<token>/<t_env>.csv [--episode 0] [--out DIR]
    python src/tools/plot_options.py --archive docs/results/GRID_traces.json --run <token> [--t-env N] \
        --out DIR [--episode 0]

Figure 4: per-agent option timeline over one episode, one colour per option.
Figure 5: action counts per option, one panel per agent, over the same episode.
Both are written as ``<t_env>_ep<episode>_option_timeline.png`` and ``..._action_counts.png``,
beside the trace (or in ``--out``, which an archive's entry needs); ``--t-env`` defaults to the
run's largest in the archive. Action names come from ``--action-names`` (comma separated), else
from the archived entry or the ``action_names.json`` the run wrote beside the traces (the env's
names, e.g. SMAX N/E/S/W/stop/attack-k), else ``a<k>``. An unreadable trace, names file or archive,
or a run or t_env the archive does not hold, is an error (exit status 1); an episode the trace
does not hold exits with status 2.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from utils.trace_archive import (Row, TraceArchiveError, TraceEntry, TraceFileError, read_action_names,  # noqa: E402
                                 read_trace_archive, read_trace_csv, trace_rows, uncovered_action)


class SelectionError(ValueError):
    """The arguments name no trace to draw (no such archive, run or t_env)."""


@dataclass
class Trace:
    """What the figures are drawn from, read from a CSV or an archive alike: every row of the
    trace (``read_trace``'s dicts), the action names, where the figures go and what their names
    start with (``<t_env>``), and how messages name the trace."""

    rows: list[Row]
    names: list[str]
    out: Path
    stem: str
    label: str


def read_trace(path: Path) -> list[Row]:
    """Rows of a trace CSV with ints for episode/t/agent/option/action and a float reward
    (read strictly: ``utils.trace_archive.read_trace_csv``)."""
    return trace_rows(read_trace_csv(path))


def load_action_names(trace: Path, rows: list[Row], given: str | None) -> list[str]:
    """``given`` (comma separated), else ``action_names.json`` beside ``trace``, else ``a<k>``."""
    if given:
        return given.split(",")
    names_file = trace.parent / "action_names.json"
    if names_file.is_file():
        return read_action_names(names_file)
    return [f"a{k}" for k in range(max(row["action"] for row in rows) + 1)]


def trace_from_csv(path: Path, out: Path | None, given_names: str | None) -> Trace:
    """The trace of a ``<t_env>.csv``; figures beside it unless ``out``."""
    rows = read_trace(path)
    return Trace(rows, load_action_names(path, rows, given_names), out or path.parent, path.stem, str(path))


def archived_entry(archive: Path, run: str, t_env: int | None) -> TraceEntry:
    """The entry of ``run`` at ``t_env`` (default: its largest) in ``archive``; SelectionError
    listing what the archive holds when there is none."""
    if not archive.is_file():
        raise SelectionError(f"{archive}: no such archive")
    entries = {(e.run, e.t_env): e for e in read_trace_archive(archive)}
    held: dict[str, list[int]] = {}
    for run_, step in sorted(entries):
        held.setdefault(run_, []).append(step)
    if run not in held:
        listing = "; ".join(f"{r} (t_env {', '.join(map(str, steps))})" for r, steps in held.items())
        raise SelectionError(f"{archive} holds no run {run} (it holds: {listing or 'none'})")
    step = held[run][-1] if t_env is None else t_env
    if step not in held[run]:
        raise SelectionError(f"{archive} holds run {run} at t_env {', '.join(map(str, held[run]))}, not {step}")
    return entries[(run, step)]


def trace_from_archive(archive: Path, run: str, t_env: int | None, out: Path, given_names: str | None) -> Trace:
    """The trace of an archived entry, named as its CSV would be (``<t_env>``), with its action names."""
    entry = archived_entry(archive, run, t_env)
    names = given_names.split(",") if given_names else entry.action_names
    return Trace(entry.rows(), names, out, str(entry.t_env), f"{archive} ({run}, t_env {entry.t_env})")


def option_colours(n_options: int) -> list:
    cmap = plt.get_cmap("tab10")
    return [cmap(k % 10) for k in range(n_options)]


def plot_timeline(rows: list[dict], n_options: int, path: Path) -> Path:
    """Figure 4: one row per agent, a coloured cell per step for the option it executes."""
    agents = sorted({row["agent"] for row in rows})
    colours = option_colours(n_options)
    length = max(row["t"] for row in rows) + 1
    fig, ax = plt.subplots(figsize=(max(6.0, length * 0.12), 0.6 * len(agents) + 1.2))
    for row in rows:
        ax.broken_barh([(row["t"], 1)], (row["agent"] - 0.4, 0.8), facecolors=colours[row["option"]])
    ax.set_yticks(agents, [f"agent {a + 1}" for a in agents])
    ax.set_xlim(0, length)
    ax.set_xlabel("time step")
    ax.invert_yaxis()
    ax.legend(handles=[Patch(color=colours[k], label=f"ω{k + 1}") for k in range(n_options)],
              loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(agents) < 4 else -0.15), ncol=n_options, frameon=False)
    ax.set_title("options executed per agent")
    return _save(fig, path)


def plot_action_counts(rows: list[dict], n_options: int, names: list[str], path: Path) -> Path:
    """Figure 5: per agent, how often each action is taken under each option (grouped bars)."""
    agents = sorted({row["agent"] for row in rows})
    colours = option_colours(n_options)
    counts = {(a, k, u): 0 for a in agents for k in range(n_options) for u in range(len(names))}
    for row in rows:
        counts[(row["agent"], row["option"], row["action"])] += 1
    fig, axes = plt.subplots(len(agents), 1, figsize=(max(6.0, 0.5 * len(names) * n_options / 2), 2.2 * len(agents)),
                             sharex=True, squeeze=False)
    width = 0.8 / n_options
    for ax, a in zip(axes[:, 0], agents):
        for k in range(n_options):
            xs = [u + (k - (n_options - 1) / 2) * width for u in range(len(names))]
            ax.bar(xs, [counts[(a, k, u)] for u in range(len(names))], width, color=colours[k], label=f"ω{k + 1}")
        ax.set_ylabel(f"agent {a + 1}")
    axes[-1, 0].set_xticks(range(len(names)), names, rotation=45, ha="right")
    axes[0, 0].legend(ncol=n_options, fontsize="small", frameon=False)
    axes[0, 0].set_title("action counts per option")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def read_input(args: argparse.Namespace) -> Trace:
    """The trace the arguments name: the CSV, or the archive's entry."""
    if args.archive:
        return trace_from_archive(args.archive, args.run, args.t_env, args.out, args.action_names)
    return trace_from_csv(args.trace, args.out, args.action_names)


def draw(trace: Trace, episode: int, n_options: int) -> list[Path]:
    """Figures 4 and 5 of one episode of ``trace`` (which holds it); returns their paths."""
    rows = [row for row in trace.rows if row["episode"] == episode]
    stem = f"{trace.stem}_ep{episode}"
    return [plot_timeline(rows, n_options, trace.out / f"{stem}_option_timeline.png"),
            plot_action_counts(rows, n_options, trace.names, trace.out / f"{stem}_action_counts.png")]


def main(argv: list[str]) -> int:
    """Draw the figures of the trace the arguments name; exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trace", type=Path, nargs="?", help="a results/option_traces/<token>/<t_env>.csv file")
    parser.add_argument("--archive", type=Path, default=None, help="a trace archive (JSON) to draw from instead")
    parser.add_argument("--run", default=None, help="the archived run (token) to draw")
    parser.add_argument("--t-env", type=int, default=None, help="its archived t_env (default: its largest)")
    parser.add_argument("--episode", type=int, default=0, help="episode of the trace to draw")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default: beside the trace)")
    parser.add_argument("--n-options", type=int, default=0, help="options per agent (default: the trace's largest + 1)")
    parser.add_argument("--action-names", default=None, help="comma-separated action names")
    args = parser.parse_args(argv)
    if (args.trace is None) == (args.archive is None):
        parser.error("give either a trace CSV or --archive FILE --run TOKEN")
    if args.archive and not (args.run and args.out):
        parser.error("--archive needs --run and --out")
    if not args.archive and (args.run or args.t_env is not None):
        parser.error("--run and --t-env select an entry of --archive")
    try:
        trace = read_input(args)
    except (TraceFileError, TraceArchiveError, SelectionError) as err:
        print(f"plot_options: {err}", file=sys.stderr)
        return 1
    missing = uncovered_action(trace.names, [row["action"] for row in trace.rows])
    if missing is not None:
        print(f"plot_options: {len(trace.names)} action names, but {trace.label} takes action {missing}", file=sys.stderr)
        return 1
    episodes = sorted({row["episode"] for row in trace.rows})
    if args.episode not in episodes:
        print(f"{trace.label} has no episode {args.episode} (episodes: {episodes})", file=sys.stderr)
        return 2
    n_options = args.n_options or max(row["option"] for row in trace.rows) + 1
    for path in draw(trace, args.episode, n_options):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
