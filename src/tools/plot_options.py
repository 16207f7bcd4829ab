"""Draw the paper's option figures from a trace CSV written by a test phase (utils/option_analytics).

    python src/tools/plot_options.py results/option_traces/<token>/<t_env>.csv [--episode 0] [--out DIR]

Figure 4: per-agent option timeline over one episode, one colour per option.
Figure 5: action counts per option, one panel per agent, over the same episode.
Action names come from ``--action-names`` (comma separated), else from the ``action_names.json``
the run wrote beside the traces (the env's names, e.g. SMAX N/E/S/W/stop/attack-k), else ``a<k>``.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402


def read_trace(path: Path) -> list[dict[str, int | float]]:
    """Rows of a trace CSV with ints for episode/t/agent/option/action and a float reward."""
    with open(path, newline="") as f:
        return [{**{k: int(row[k]) for k in ("episode", "t", "agent", "option", "action")}, "reward": float(row["reward"])}
                for row in csv.DictReader(f)]


def load_action_names(trace: Path, rows: list[dict], given: str | None) -> list[str]:
    """``given`` (comma separated), else ``action_names.json`` beside ``trace``, else ``a<k>``."""
    if given:
        return given.split(",")
    names_file = trace.parent / "action_names.json"
    if names_file.is_file():
        return json.loads(names_file.read_text())
    return [f"a{k}" for k in range(max(row["action"] for row in rows) + 1)]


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


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trace", type=Path, help="a results/option_traces/<token>/<t_env>.csv file")
    parser.add_argument("--episode", type=int, default=0, help="episode of the trace to draw")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default: beside the trace)")
    parser.add_argument("--n-options", type=int, default=0, help="options per agent (default: the trace's largest + 1)")
    parser.add_argument("--action-names", default=None, help="comma-separated action names")
    args = parser.parse_args(argv)
    rows = read_trace(args.trace)
    episode = [row for row in rows if row["episode"] == args.episode]
    if not episode:
        print(f"{args.trace} has no episode {args.episode} (episodes: {sorted({r['episode'] for r in rows})})",
              file=sys.stderr)
        return 2
    n_options = args.n_options or max(row["option"] for row in rows) + 1
    names = load_action_names(args.trace, rows, args.action_names)
    out = args.out or args.trace.parent
    stem = f"{args.trace.stem}_ep{args.episode}"
    for path in (plot_timeline(episode, n_options, out / f"{stem}_option_timeline.png"),
                 plot_action_counts(episode, n_options, names, out / f"{stem}_action_counts.png")):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
