"""Shared helpers of the SMAX tests: hand-built states and the JaxMARL test vectors."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from envs.smax import SMAXState, SMAXWorld

# a copy of the spec's smax_testvectors.json (jaxmarl 0.2.0), shipped with the tests so that
# they check the same things in every clone
VECTORS_PATH = Path(__file__).resolve().parent / "data" / "smax_testvectors.json"


@pytest.fixture(scope="session")
def vectors() -> dict:
    return json.loads(VECTORS_PATH.read_text())


def build_state(world: SMAXWorld, positions, health=None, alive=None, types=None, cooldowns=None,
                prev_moves=None, prev_attacks=None, step: int = 0, prev_actions=None) -> SMAXState:
    """A one-env state (B = 1) from per-unit lists; omitted fields take reset-like defaults."""
    n = world.num_units
    types = np.zeros(n, dtype=np.uint8) if types is None else np.asarray(types, dtype=np.uint8)
    health = world.unit_type_health[types] if health is None else np.asarray(health, dtype=np.float32)
    alive = health > 0 if alive is None else np.asarray(alive, dtype=bool)
    return SMAXState(
        unit_positions=np.asarray(positions, dtype=np.float32).reshape(1, n, 2),
        unit_alive=alive.reshape(1, n),
        unit_teams=world.team.astype(np.float32).reshape(1, n),
        unit_health=health.astype(np.float32).reshape(1, n),
        unit_types=types.reshape(1, n),
        unit_weapon_cooldowns=np.zeros((1, n), np.float32) if cooldowns is None
        else np.asarray(cooldowns, np.float32).reshape(1, n),
        prev_movement_actions=np.zeros((1, n, 2), np.float32) if prev_moves is None
        else np.asarray(prev_moves, np.float32).reshape(1, n, 2),
        prev_attack_actions=np.zeros((1, n), np.int32) if prev_attacks is None
        else np.asarray(prev_attacks, np.int32).reshape(1, n),
        prev_actions=np.zeros((1, n), np.int32) if prev_actions is None
        else np.asarray(prev_actions, np.int32).reshape(1, n),
        step=np.asarray([step], dtype=np.int32),
        done=np.zeros(1, dtype=bool),
    )


@pytest.fixture
def make_state() -> Callable[..., SMAXState]:
    return build_state
