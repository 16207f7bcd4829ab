"""Replays: one SMAX state as an RGB array (matplotlib, Agg) and an episode as a GIF (imageio)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from envs.smax.observations import N_MOVE_ACTIONS  # noqa: E402
from envs.smax.scenarios import UNIT_TYPE_SHORT  # noqa: E402
from envs.smax.state import SMAXState  # noqa: E402
from envs.smax.world import SMAXWorld  # noqa: E402

TEAM_COLOURS = ("tab:blue", "tab:red")
DEAD_COLOUR = "lightgrey"


def view_box(world: SMAXWorld, states: Sequence[SMAXState], index: int = 0, margin: float = 3.0,
             min_span: float = 12.0) -> tuple[float, float, float, float]:
    """Square ``(x0, x1, y0, y1)`` around every unit of env ``index`` in ``states``, within the map
    (plus a small border so that walls stay visible)."""
    pos = np.concatenate([s.unit_positions[index] for s in states])
    low, high = pos.min(axis=0) - margin, pos.max(axis=0) + margin
    span = max(min_span, float((high - low).max()))
    centre = (low + high) / 2
    x0 = float(np.clip(centre[0] - span / 2, -1.0, max(-1.0, world.map_width + 1.0 - span)))
    y0 = float(np.clip(centre[1] - span / 2, -1.0, max(-1.0, world.map_height + 1.0 - span)))
    return x0, x0 + span, y0, y0 + span


def render_state(world: SMAXWorld, state: SMAXState, index: int = 0, size_px: int = 480,
                 view: tuple[float, float, float, float] | None = None) -> np.ndarray:
    """RGB frame ``[size_px, size_px, 3]`` uint8 of env ``index`` of ``state``.

    Units are circles of their true radius, blue allies and red enemies (grey when dead), with
    their type letter and a health bar; a line joins each alive unit to the target of its last
    attack action (solid when in attack range, dotted when not). ``view`` is the shown
    ``(x0, x1, y0, y1)`` box, by default zoomed on the units; the map border is drawn in black.
    """
    view = view_box(world, [state], index) if view is None else view
    dpi = 100
    fig = plt.Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.07, 0.05, 0.9, 0.87))
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[2], view[3])
    ax.add_patch(Rectangle((0, 0), world.map_width, world.map_height, fill=False, color="black", lw=2))
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    pos = state.unit_positions[index]
    alive = state.unit_alive[index]
    types = state.unit_types[index].astype(int)
    health = state.unit_health[index] / world.unit_type_health[types]
    radius = world.unit_type_radiuses[types]
    team = world.team.astype(int)
    ally_alive, enemy_alive = int(alive[: world.num_allies].sum()), int(alive[world.num_allies:].sum())
    fig.suptitle(f"{world.map_name}  step {int(state.step[index])}  allies {ally_alive}/{world.num_allies}"
                 f"  enemies {enemy_alive}/{world.num_enemies}", fontsize=10)

    for i in range(world.num_units):
        action = int(state.prev_attack_actions[index, i])
        if not alive[i] or action < N_MOVE_ACTIONS:
            continue
        target = int(world.attack_targets[i, action])
        if not alive[target]:
            continue
        in_range = np.linalg.norm(pos[target] - pos[i]) < world.unit_type_attack_ranges[types[i]]
        ax.plot(*zip(pos[i], pos[target]), color=TEAM_COLOURS[team[i]], lw=1.0, alpha=0.8,
                linestyle="-" if in_range else ":")
    for i in range(world.num_units):
        colour = TEAM_COLOURS[team[i]] if alive[i] else DEAD_COLOUR
        ax.add_patch(Circle(pos[i], radius[i], color=colour, alpha=1.0 if alive[i] else 0.6))
        ax.text(pos[i][0], pos[i][1], UNIT_TYPE_SHORT[types[i]], ha="center", va="center", fontsize=8, color="white")
        if alive[i]:
            width = 2 * radius[i]
            corner = (pos[i][0] - radius[i], pos[i][1] + radius[i] + 0.1)
            ax.add_patch(Rectangle(corner, width, 0.15, color="black", lw=0))
            ax.add_patch(Rectangle(corner, width * float(health[i]), 0.15, color="limegreen", lw=0))
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def save_gif(world: SMAXWorld, states: Sequence[SMAXState], path: str | Path, index: int = 0,
             fps: float = 4.0) -> Path:
    """Write env ``index`` of each state in ``states`` as one GIF frame; returns the path."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    view = view_box(world, states, index)  # one view for the whole episode
    frames = [render_state(world, s, index, view=view) for s in states]
    # imageio 2.3x reads a GIF frame duration in milliseconds.
    imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    return path
