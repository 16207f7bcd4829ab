"""Start positions and unit types of a reset: the standard layout and SMAX's SMACv2 generators."""
from __future__ import annotations

from typing import Protocol

import numpy as np

from envs.smax.scenarios import Scenario
from envs.smax.streams import RNG, uniform

N_UNIT_TYPES = 6


class SpawnWorld(Protocol):
    """What a reset's layout reads of the world it spawns (an ``envs.smax.world.SMAXWorld``, which
    imports this module: naming the class here would make the two modules import each other)."""

    scenario: Scenario
    num_allies: int
    num_enemies: int
    num_units: int
    map_width: float
    map_height: float
    team: np.ndarray  # [N] bool, True for enemies
    jaxmarl_002: bool


def reset_layout(world: SpawnWorld, rng: RNG, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(positions [B, N, 2] float32, types [B, N] int64)`` before the reset's push pass.

    Draws per env, in this order: positions (one block), then unit types (SMACv2 maps only).
    """
    scenario = world.scenario
    if scenario.smacv2_position_generation:
        positions = _surround_or_reflect(world, rng, batch_size)
    else:
        positions = _standard(world, rng, batch_size)
    if scenario.smacv2_unit_type_generation:
        types = _mirrored_uniform_types(world, rng, batch_size)
    else:
        types = np.broadcast_to(np.asarray(scenario.unit_types, dtype=np.int64), (batch_size, world.num_units)).copy()
    return positions, types


def _standard(world: SpawnWorld, rng: RNG, batch_size: int) -> np.ndarray:
    """Allies around (W/4, H/2), enemies around (3W/4, H/2), each coordinate + U(-2, 2).

    jaxmarl 0.0.2 fixes the centres at (8, 16) and (24, 16), those of a 32 x 32 map, whatever
    the map size."""
    w, h = (32.0, 32.0) if world.jaxmarl_002 else (world.map_width, world.map_height)
    centres = np.where(world.team[:, None], [3 * w / 4, h / 2], [w / 4, h / 2]).astype(np.float32)
    noise = uniform(rng, batch_size, (world.num_units, 2)) * 4.0 - 2.0
    return (centres + noise).astype(np.float32)


def _surround_or_reflect(world: SpawnWorld, rng: RNG, batch_size: int) -> np.ndarray:
    """SMACv2 ``SurroundAndReflectPositionDistribution``; each layout with probability 1/2.

    Reflect: allies uniform in [0, W/2] x [0, H]; enemy k < n_allies mirrors ally k to
    (W - x, y); extra enemies uniform in [W/2, W] x [0, H]. Surround: a fair coin picks the
    inside team, placed at the centre + U(-2, 2); every outside unit joins one of 4 corner
    groups uniformly; group g sits at t_g centre + (1 - t_g) corner_g, t_g ~ U(0, 1), and each
    unit adds U(-2, 2) noise. Units may spawn on or beyond a wall (they die in the first substep).
    """
    na, ne, n = world.num_allies, world.num_enemies, world.num_units
    w, h = world.map_width, world.map_height
    draws = uniform(rng, batch_size, (5 * n + 6,))
    spread = draws[:, : 2 * n].reshape(batch_size, n, 2)
    noise = draws[:, 2 * n : 4 * n].reshape(batch_size, n, 2) * 4.0 - 2.0
    group = np.minimum((draws[:, 4 * n : 5 * n] * 4).astype(np.int64), 3)
    t = draws[:, 5 * n : 5 * n + 4]
    use_surround = draws[:, 5 * n + 4] < 0.5
    allies_inside = draws[:, 5 * n + 5] < 0.5

    reflect = np.empty((batch_size, n, 2), dtype=np.float32)
    reflect[:, :na, 0] = spread[:, :na, 0] * (w / 2)
    reflect[:, :na, 1] = spread[:, :na, 1] * h
    mirrored = min(na, ne)
    reflect[:, na : na + mirrored, 0] = w - reflect[:, :mirrored, 0]
    reflect[:, na : na + mirrored, 1] = reflect[:, :mirrored, 1]
    reflect[:, na + mirrored :, 0] = w / 2 + spread[:, na + mirrored :, 0] * (w / 2)
    reflect[:, na + mirrored :, 1] = spread[:, na + mirrored :, 1] * h

    centre = np.asarray([w / 2, h / 2], dtype=np.float32)
    corners = np.asarray([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]], dtype=np.float32)
    group_points = t[..., None] * centre + (1.0 - t[..., None]) * corners  # [B, 4, 2]
    outside = np.take_along_axis(group_points, group[..., None], axis=1) + noise
    inside = centre + noise
    unit_inside = np.where(allies_inside[:, None], ~world.team, world.team)
    surround = np.where(unit_inside[..., None], inside, outside)
    return np.where(use_surround[:, None, None], surround, reflect).astype(np.float32)


def _mirrored_uniform_types(world: SpawnWorld, rng: RNG, batch_size: int) -> np.ndarray:
    """SMACv2 ``UniformUnitTypeDistribution``: allies uniform over the 6 types, the first
    min(n_allies, n_enemies) enemies copy them; extra enemies stay marines (JaxMARL discards
    their random draw)."""
    na, ne = world.num_allies, world.num_enemies
    draws = uniform(rng, batch_size, (na,))
    ally_types = np.minimum((draws * N_UNIT_TYPES).astype(np.int64), N_UNIT_TYPES - 1)
    types = np.zeros((batch_size, na + ne), dtype=np.int64)
    types[:, :na] = ally_types
    mirrored = min(na, ne)
    types[:, na : na + mirrored] = ally_types[:, :mirrored]
    return types
