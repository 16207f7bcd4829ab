"""Rendering of states to RGB frames and of episodes to GIFs."""
from __future__ import annotations

import numpy as np

from envs.smax import SMAXWorld
from envs.smax.render import render_state, save_gif, view_box


def count_colour(frame: np.ndarray, rgb: tuple[int, int, int], tol: int = 30) -> int:
    return int((np.abs(frame.astype(int) - rgb).max(axis=-1) < tol).sum())


BLUE, RED = (31, 119, 180), (214, 39, 40)  # matplotlib tab:blue, tab:red


def test_frame_shows_both_teams_and_dead_units_in_grey(make_state):
    world = SMAXWorld("3m")
    state = make_state(world, [[10, 10], [11, 12], [12, 10], [14, 10], [15, 12], [16, 10]],
                       health=[45, 45, 45, 0, 0, 20], prev_attacks=[5, 0, 0, 0, 0, 6])
    frame = render_state(world, state, size_px=320)
    assert frame.shape == (320, 320, 3) and frame.dtype == np.uint8
    assert count_colour(frame, BLUE) > 2 * count_colour(frame, RED) > 0  # 3 allies, 1 enemy alive
    state.unit_alive[0, 3:] = False
    state.unit_health[0, 3:] = 0
    assert count_colour(render_state(world, state, size_px=320), RED) == 0


def test_view_box_contains_all_units():
    world = SMAXWorld("3m")
    states = [world.reset(np.random.default_rng(s), 1) for s in range(3)]
    x0, x1, y0, y1 = view_box(world, states)
    pos = np.concatenate([s.unit_positions[0] for s in states])
    assert (pos[:, 0] > x0).all() and (pos[:, 0] < x1).all() and (pos[:, 1] > y0).all() and (pos[:, 1] < y1).all()
    assert abs((x1 - x0) - (y1 - y0)) < 1e-9


def test_gif_has_one_frame_per_state(tmp_path):
    import imageio.v2 as imageio

    world = SMAXWorld("3m")
    rng = np.random.default_rng(0)
    states = [world.reset(rng, 2)]
    for _ in range(3):
        states.append(world.step(states[-1], np.full((2, 6), 1), rng)[0])
    path = save_gif(world, states, tmp_path / "replays" / "episode.gif", index=1)
    assert path.exists()
    assert len(imageio.mimread(path)) == 4
