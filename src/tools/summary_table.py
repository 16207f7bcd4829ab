"""The summary rows of ``collect.py`` as the Markdown table the docs print.

One row per (task, alg, variant): the task is the map for SMAX and the env otherwise, then the
variant keys, the number of seeds, and per metric ``median [p25, p75]`` over seeds (the median
alone where the band has no width, ``-`` where the metric was not logged). A metric that no row
logged gets no column. Each metric's column has one number format for all its rows, so that rows
compare by eye: 1 decimal where the column's largest |median| is at least 1, 2 decimals from 0.1,
3 below (a win rate: 0.54; a return: 14.3; an option switch rate: 0.003).
"""
from __future__ import annotations

from typing import Any


def column_decimals(medians: list[float]) -> int:
    """Decimals for a column whose medians are ``medians``: 1, 2 or 3 by the largest |median|."""
    largest = max((abs(m) for m in medians), default=0.0)
    if largest >= 1.0:
        return 1
    return 2 if largest >= 0.1 or largest == 0.0 else 3


def band(median: float, p25: float, p75: float, decimals: int) -> str:
    """``median [p25, p75]``, or the median alone when p25 and p75 print the same."""
    low, mid, high = (f"{v:.{decimals}f}" for v in (p25, median, p75))
    return mid if low == high else f"{mid} [{low}, {high}]"


def markdown_table(rows: list[dict[str, Any]], keys: list[str], metrics: list[str]) -> str:
    """``rows`` from ``collect.summarise`` (with ``{short}_median/_p25/_p75`` per short metric
    name in ``metrics``) -> a Markdown table, one line per row, grouped by task (a stable sort:
    within a task, the rows keep their order)."""
    logged = [m for m in metrics if any(row.get(f"{m}_median", "") != "" for row in rows)]
    decimals = {m: column_decimals([row[f"{m}_median"] for row in rows if row.get(f"{m}_median", "") != ""])
                for m in logged}
    header = ["task", "alg", *keys, "seeds", *logged]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in sorted(rows, key=lambda r: r["map"] or r["env"]):
        cells = [row["map"] or row["env"], row["alg"], *(str(row.get(k, "")) for k in keys), str(row["seeds"])]
        for m in logged:
            cells.append("-" if row.get(f"{m}_median", "") == "" else
                         band(row[f"{m}_median"], row[f"{m}_p25"], row[f"{m}_p75"], decimals[m]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
