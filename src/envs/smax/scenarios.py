"""SMAX unit types and the 14 registered scenarios (jaxmarl 0.2.0 ``MAP_NAME_TO_SCENARIO``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNIT_TYPE_NAMES: tuple[str, ...] = ("marine", "marauder", "stalker", "zealot", "zergling", "hydralisk")
UNIT_TYPE_SHORT: tuple[str, ...] = ("m", "M", "s", "Z", "z", "h")
MARINE, MARAUDER, STALKER, ZEALOT, ZERGLING, HYDRALISK = range(6)

# Per-type constants, indexed by unit type code (SMAX constructor defaults). Health folds the
# shields in (stalker 80+80, zealot 100+50); ranges are centre to centre.
UNIT_TYPE_STATS: dict[str, tuple[float, ...]] = {
    "unit_type_health": (45.0, 125.0, 160.0, 150.0, 35.0, 80.0),
    "unit_type_attacks": (9.0, 10.0, 13.0, 8.0, 5.0, 12.0),
    "unit_type_attack_ranges": (5.0, 6.0, 6.0, 2.0, 2.0, 5.0),
    "unit_type_sight_ranges": (9.0, 10.0, 10.0, 9.0, 8.0, 9.0),
    "unit_type_velocities": (3.15, 2.25, 4.13, 3.15, 4.13, 3.15),
    "unit_type_weapon_cooldowns": (0.61, 1.07, 1.87, 0.86, 0.5, 0.59),
    "unit_type_radiuses": (0.375, 0.5625, 0.625, 0.5, 0.375, 0.625),
}


@dataclass(frozen=True)
class Scenario:
    """One map: ``unit_types [n_allies + n_enemies]`` (allies first) and the SMACv2 flags.

    For SMACv2 maps ``unit_types`` lists nominal marines; the real types are drawn at every reset.
    """

    unit_types: tuple[int, ...]
    num_allies: int
    num_enemies: int
    smacv2_position_generation: bool = False
    smacv2_unit_type_generation: bool = False

    @property
    def num_units(self) -> int:
        return self.num_allies + self.num_enemies


def _mirror(*groups: tuple[int, int]) -> Scenario:
    """Same army on both sides; ``groups`` are (unit type, count) pairs."""
    team = tuple(t for t, count in groups for _ in range(count))
    return Scenario(team + team, len(team), len(team))


def _versus(allies: list[tuple[int, int]], enemies: list[tuple[int, int]]) -> Scenario:
    ally_types = tuple(t for t, count in allies for _ in range(count))
    enemy_types = tuple(t for t, count in enemies for _ in range(count))
    return Scenario(ally_types + enemy_types, len(ally_types), len(enemy_types))


def _smacv2(n: int) -> Scenario:
    return Scenario((MARINE,) * (2 * n), n, n, True, True)


SCENARIOS: dict[str, Scenario] = {
    "3m": _mirror((MARINE, 3)),
    "8m": _mirror((MARINE, 8)),
    "25m": _mirror((MARINE, 25)),
    "5m_vs_6m": _versus([(MARINE, 5)], [(MARINE, 6)]),
    "10m_vs_11m": _versus([(MARINE, 10)], [(MARINE, 11)]),
    "27m_vs_30m": _versus([(MARINE, 27)], [(MARINE, 30)]),
    "2s3z": _mirror((STALKER, 2), (ZEALOT, 3)),
    "3s5z": _mirror((STALKER, 3), (ZEALOT, 5)),
    "3s5z_vs_3s6z": _versus([(STALKER, 3), (ZEALOT, 5)], [(STALKER, 3), (ZEALOT, 6)]),
    "3s_vs_5z": _versus([(STALKER, 3)], [(ZEALOT, 5)]),
    "6h_vs_8z": _versus([(HYDRALISK, 6)], [(ZEALOT, 8)]),
    "smacv2_5_units": _smacv2(5),
    "smacv2_10_units": _smacv2(10),
    "smacv2_20_units": _smacv2(20),
}


def map_name_to_scenario(map_name: str) -> Scenario:
    """The registered scenario ``map_name``; ValueError listing the valid names otherwise."""
    if map_name not in SCENARIOS:
        raise ValueError(f"unknown SMAX map {map_name!r}; valid maps: {', '.join(SCENARIOS)}")
    return SCENARIOS[map_name]


def stats_array(name: str, override: tuple[float, ...] | np.ndarray | None = None) -> np.ndarray:
    """Per-type constant ``[6] float32``, the default or a constructor override."""
    values = UNIT_TYPE_STATS[name] if override is None else override
    array = np.asarray(values, dtype=np.float32)
    if array.shape != (len(UNIT_TYPE_NAMES),):
        raise ValueError(f"{name} must have one value per unit type (6), got shape {array.shape}")
    return array
