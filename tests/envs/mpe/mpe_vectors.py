"""What the MPE vector tests share: float32 tolerances against float64 references, the replay's
start and step, and a reference field as an array (vectors from benchmarks/generate_mpe_vectors.py)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data"
OBS_TOL = {"rtol": 1e-5, "atol": 1e-6}  # float32 observations vs float64 references (stored to 8 digits)
REWARD_TOL = {"rtol": 1e-6, "atol": 1e-5}


def load(name: str) -> dict:
    """The vectors file ``tests/envs/mpe/data/<name>``."""
    return json.loads((DATA / name).read_text())


def place_at_rest(world, start_pos: list) -> None:
    """Every entity of ``world`` at the reference's start position, at rest."""
    for entity, pos in zip(world.entities, start_pos):
        entity.state.p_pos = np.array(pos, dtype=np.float64)
        entity.state.p_vel = np.zeros(2)


def step_and_record(env, actions: list, out: dict[str, list]) -> None:
    """One step of the batch-1 ``env``; appends its obs [N, obs], team reward and end flags to ``out``."""
    reward, terminated, info = env.step(np.array([actions]))
    out["obs"].append(env.get_obs()[0])
    out["reward"].append(reward[0])
    out["terminated"].append(terminated[0])
    out["truncated"].append(info["truncated"][0])


def field(episode: dict, key: str) -> np.ndarray:
    """One recorded quantity over the episode's steps, float64."""
    return np.array([step[key] for step in episode["steps"]], dtype=np.float64)
