"""Learning curves from ``collect.py``'s runs.csv, in the style of the paper's figures 2, 3, 6c, 7.

    python src/tools/plot_curves.py --csv results/collected/runs.csv --metric test_return_mean \
        [--envs smax_2s3z,smax_5m_vs_6m] [--algs diomix,ldsa,qmix,vdn] [--group-by beta_lambda] \
        [--where option_value_loss=q] --out docs/figures/NAME
    python src/tools/plot_curves.py --results results --metric test_return_mean ... --out docs/figures/NAME
    python src/tools/plot_curves.py --archive docs/results/GRID.json --metric test_return_mean ... --out docs/figures/NAME

With ``--results`` it first collects the sacred records there (``collect.py``, with the
``--group-by`` and ``--where`` columns as ``--keys``) and plots from that runs.csv: results to
curves in one command. With ``--archive`` it plots the runs of a run archive alone, as collect
would tabulate them (the newest record per run and per seed), into a temporary runs.csv; the
archive is only read.

One panel per env (``smax_2s3z``: env + map, as the env configs are named), one line per alg (or
per alg and value of the ``--group-by`` column, for the ablations): the median over seeds against
env steps, with the 25-75% band. Seeds log their tests at slightly different steps, so each seed's
curve is interpolated onto the union of their steps, over the range every seed covers. Writes
NAME.png and NAME.pdf.
"""
from __future__ import annotations

import argparse
import csv
import runpy
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import ArchiveError  # noqa: E402
from tools.collect import TIDY_COLUMNS, archived_records, counted, tidy_rows, write_csv  # noqa: E402
from tools.collect import main as collect_main  # noqa: E402

Curves = dict[str, dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]]
# The columns of collect.py's runs.csv that a curve is read from.
CURVE_COLUMNS = ("alg", "env", "map", "t_env", "metric", "value", "run")


class MalformedCsv(ValueError):
    """A runs.csv that is not one collect.py writes: the message names the file, and the line."""


def env_label(env: str, map_name: str) -> str:
    """``smax_3m`` for (smax, 3m), else the env name: the names of the env configs."""
    return f"{env}_{map_name}" if map_name else env


def read_curves(path: Path, metric: str, group_by: str = "", where: dict[str, str] | None = None) -> Curves:
    """``{env label: {line label: {run: (t_env, values)}}}`` for ``metric``; a line is an alg,
    or ``alg KEY=value`` with ``group_by``; rows failing a ``where`` column=value are dropped.
    Raises MalformedCsv for a file that is not a whole runs.csv (no CURVE_COLUMNS, a row with
    more or fewer fields than the header, a t_env or value that is not a number), so that no
    curve is drawn from part of one; ValueError for a ``group_by`` / ``where`` column it lacks."""
    where = where or {}
    curves: dict[str, dict[str, dict[str, list[tuple[float, float]]]]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        try:
            columns = reader.fieldnames or []
            absent = [c for c in CURVE_COLUMNS if c not in columns]
            if absent:
                raise MalformedCsv(f"{path}: no column {', '.join(absent)}: not a runs.csv of collect.py")
            missing = [c for c in [group_by, *where] if c and c not in columns]
            if missing:
                raise ValueError(f"{path} has no column {', '.join(missing)} "
                                 f"(add it with: collect.py --keys {','.join(missing)})")
            for row in reader:
                if None in row or None in row.values():
                    raise MalformedCsv(f"{path} line {reader.line_num}: not the header's {len(columns)} fields "
                                       f"(a file cut short, or not written by collect.py)")
                if row["metric"] != metric or any(row[k] != v for k, v in where.items()):
                    continue
                line = f"{row['alg']} {group_by}={row[group_by]}" if group_by else row["alg"]
                points = curves.setdefault(env_label(row["env"], row["map"]), {}).setdefault(line, {})
                at = (path, reader.line_num, row)
                points.setdefault(row["run"], []).append((number(*at, "t_env"), number(*at, "value")))
        except (csv.Error, UnicodeDecodeError) as err:
            at_line = f"{path} line {reader.line_num}" if reader.line_num else str(path)  # 0: in the header
            raise MalformedCsv(f"{at_line}: {err}") from None
    return {env: {line: {run: tuple(np.array(v) for v in zip(*sorted(pts))) for run, pts in runs.items()}
                  for line, runs in lines.items()} for env, lines in curves.items()}


def number(path: Path, line: int, row: dict[str, str], column: str) -> float:
    """``row[column]`` of a runs.csv row as a number (NaN and inf are numbers: a diverged run logs
    them); raises MalformedCsv naming the file, line and column of a text that is not one."""
    try:
        return float(row[column])
    except ValueError:
        raise MalformedCsv(f"{path} line {line}: {column} {row[column]!r} is not a number") from None


def band(runs: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(steps, 25th percentile, median, 75th percentile) over the runs, on the union of their
    steps within the range all of them cover."""
    lo = max(steps[0] for steps, _ in runs.values())
    hi = min(steps[-1] for steps, _ in runs.values())
    grid = np.unique(np.concatenate([steps for steps, _ in runs.values()]))
    grid = grid[(grid >= lo) & (grid <= hi)]
    values = np.stack([np.interp(grid, steps, vals) for steps, vals in runs.values()])
    p25, median, p75 = np.percentile(values, [25, 50, 75], axis=0)
    return grid, p25, median, p75


def plot(curves: Curves, metric: str, out: Path, envs: list[str] = (), lines: list[str] = (),
         title: str = "") -> list[Path]:
    """Draw one panel per env (in ``envs`` order when given) and save ``out``.png and .pdf."""
    panels = list(envs) or sorted(curves)
    absent = [e for e in panels if e not in curves]
    if absent or not panels:
        raise ValueError(f"no '{metric}' data for {', '.join(absent) or 'any env'} (have: {', '.join(sorted(curves))})")
    names = sorted({line for env in panels for line in curves[env]}, key=lambda n: _order(n, lines))
    colours = {name: plt.get_cmap("tab10")(i % 10) for i, name in enumerate(names)}
    width = 4.2 * len(panels)
    # As many legend columns as fit the figure's width (about 0.08 in per character), so that
    # the legend below the panels is never cut off; the figure grows by its rows.
    ncol = max(1, min(len(names), int(width // (0.08 * max(map(len, names)) + 0.6))))
    legend_h = 0.25 * -(-len(names) // ncol) + 0.15
    fig, axes = plt.subplots(1, len(panels), figsize=(width, 3.4 + legend_h), squeeze=False)
    for ax, env in zip(axes[0], panels):
        for name in sorted(curves[env], key=lambda n: _order(n, lines)):
            steps, p25, median, p75 = band(curves[env][name])
            ax.plot(steps, median, color=colours[name])
            ax.fill_between(steps, p25, p75, color=colours[name], alpha=0.25, linewidth=0)
        seeds = sorted({len(runs) for runs in curves[env].values()})
        count = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        ax.set_title(f"{env} ({count} seed{'' if count == '1' else 's'})")
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(metric)
    handles = [Line2D([], [], color=colours[name]) for name in names]
    fig.legend(handles, names, loc="lower center", ncol=ncol, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, legend_h / (3.4 + legend_h), 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = [out.with_name(out.name + ext) for ext in (".png", ".pdf")]
    for path in paths:
        fig.savefig(path, dpi=150)
    plt.close(fig)
    return paths


def keep_algs(curves: Curves, algs: list[str]) -> Curves:
    """Only the lines of ``algs`` (all when empty); envs left without a line are dropped."""
    if not algs:
        return curves
    kept = {env: {n: r for n, r in lines.items() if n.split(" ")[0] in algs} for env, lines in curves.items()}
    return {env: lines for env, lines in kept.items() if lines}


def _order(name: str, lines: list[str]) -> tuple[int, str]:
    """``--algs`` order first (by the alg part of a line name), then alphabetical."""
    alg = name.split(" ")[0]
    return (lines.index(alg) if alg in lines else len(lines), name)


def archive_csv(archive: Path, keys: list[str], folder: Path) -> Path:
    """The runs.csv collect would write for the runs of ``archive`` alone, with the variant keys
    and ``keys`` as columns, written into ``folder``; the archive is not rewritten."""
    records, columns = counted(archived_records(archive), keys)
    return write_csv(folder / "runs.csv", tidy_rows(records, columns), TIDY_COLUMNS + columns)


def main(argv: list[str] | None = None) -> int:
    """Draw the figure the flags describe; 0 on success, 1 for a malformed runs.csv, 2 for a
    missing file, column or env."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--csv", type=Path, default=Path("results/collected/runs.csv"))
    parser.add_argument("--results", type=Path, default=None,
                        help="collect this local_results_path first (into RESULTS/collected) and plot its runs.csv")
    parser.add_argument("--archive", type=Path, default=None, help="plot the runs of this run archive (read only)")
    parser.add_argument("--metric", default="test_return_mean")
    parser.add_argument("--envs", default="", help="comma-separated panels, e.g. smax_2s3z,smax_5m_vs_6m (default: all)")
    parser.add_argument("--algs", default="", help="comma-separated algs to draw, in legend order (default: all)")
    parser.add_argument("--group-by", default="", help="a runs.csv column: one line per alg and value (ablations)")
    parser.add_argument("--where", action="append", default=[], metavar="COLUMN=VALUE", help="keep only these rows")
    parser.add_argument("--title", default="")
    parser.add_argument("--out", type=Path, required=True, help="output path without extension")
    args = parser.parse_args(argv)
    if args.results is not None and args.archive is not None:
        parser.error("--results and --archive are two sources: give one")
    where = dict(item.split("=", 1) for item in args.where)
    algs = [a for a in args.algs.split(",") if a]
    if args.results is not None:
        keys = ",".join(k for k in [args.group_by, *where] if k)
        if collect_main(["--results", str(args.results), "--keys", keys]) != 0:
            return 2
        args.csv = args.results / "collected" / "runs.csv"
    try:
        if args.archive is not None:
            args.csv = archive_csv(args.archive, [k for k in [args.group_by, *where] if k], Path(tempfile.mkdtemp()))
        curves = keep_algs(read_curves(args.csv, args.metric, args.group_by, where), algs)
        paths = plot(curves, args.metric, args.out, [e for e in args.envs.split(",") if e], algs, args.title)
    except MalformedCsv as err:
        print(f"plot_curves: {err}", file=sys.stderr)
        return 1
    except (OSError, ValueError, ArchiveError) as err:
        print(f"plot_curves: {err}", file=sys.stderr)
        return 2
    print("\n".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
