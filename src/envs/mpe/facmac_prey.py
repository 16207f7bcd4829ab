"""The prey of FACMAC's predator-prey (Peng et al. 2021): sample escape points, score, move.

Each step the prey draws ``N_SAMPLES`` = 100 candidate offsets in the unit disc (radius
``sqrt(U(0, 1))``) around a centre, keeps those that pass a contact filter against the
predators, and heads for the kept candidate farthest from one reference predator; with none kept
it applies no force. The chosen offset *is* the prey's force (norm <= 1): a scripted agent's
action is not scaled by its ``accel`` (4.0) in either source, so the prey pushes at most a third
as hard as a predator (3.0) and its terminal speed, ``|u| * dt / damping`` <= 0.4, stays far
below its speed limit 1.3.

Two readings, which differ in four places (``VARIANTS``):

=========  ========================================  ==========================================
           ``"facmac"`` (oxwhirl/facmac,             ``"jaxmarl"`` (JaxMARL 0.2.0,
           ``continuous_pred_prey_3a.py``, "min")    ``SimpleFacmacMPE3a``, score "min")
=========  ========================================  ==========================================
centre     the prey                                  the last predator (``step_env`` passes
                                                     index ``len(u) - 1`` of the predators-only
                                                     force array), with its size
angle      ``pi * U(0, 2)``, uniform                 ``pi * sqrt(U(0, 2))``: only [0, pi*sqrt 2]
kept       candidates touching no predator           candidates touching at least one predator
                                                     (``jnp.where``'s branches swapped)
reference  the predator nearest the prey             predator 0 (argmin over a scalar sum)
=========  ========================================  ==========================================

Both sources round the chosen offset to float32 (``dtype=np.float32`` / ``jnp.float32``); FACMAC
also scores in float32 (its score array is float32), so two candidates within a float32 rounding
of each other tie and the first wins. The ``"facmac"`` reading does both; the ``"jaxmarl"`` one
keeps float64 throughout (JaxMARL itself runs in float32 end to end, which no float64 world
reproduces bit for bit; the forces agree to about 1e-7).

"Touching" is mpe2's collision test, distance < size + size. So JaxMARL's prey nearly always
takes a short step (< 0.15, a candidate that touches the centre predator itself) in the
direction that leads from the last predator away from the first, and it steers into a predator
whenever one is within about 1.15 of the last one.
"""
from __future__ import annotations

import numpy as np

N_SAMPLES = 100
VARIANTS = ("jaxmarl", "facmac")


def prey_force(
    prey_pos: np.ndarray,
    prey_size: float,
    pred_pos: np.ndarray,
    pred_size: np.ndarray,
    rng: np.random.Generator,
    variant: str,
) -> np.ndarray:
    """The prey's force for one step.

    prey_pos [2]; pred_pos [P, 2]; pred_size [P]; ``rng`` gives the 2 x ``N_SAMPLES`` uniforms
    (lengths first, then angles). Returns [2] float64 with norm <= 1.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
    pred_pos, pred_size = np.asarray(pred_pos, dtype=np.float64), np.asarray(pred_size, dtype=np.float64)
    if variant == "jaxmarl":
        centre, centre_size, reference = pred_pos[-1], pred_size[-1], 0
    else:
        centre, centre_size = np.asarray(prey_pos, dtype=np.float64), prey_size
        reference = int(np.argmin(np.hypot(*(pred_pos - centre).T)))
    length = np.sqrt(rng.uniform(0.0, 1.0, N_SAMPLES))
    turns = rng.uniform(0.0, 2.0, N_SAMPLES)
    angle = np.pi * (np.sqrt(turns) if variant == "jaxmarl" else turns)
    x, y = length * np.cos(angle), length * np.sin(angle)
    dist = np.hypot((centre[0] + x)[:, None] - pred_pos[:, 0], (centre[1] + y)[:, None] - pred_pos[:, 1])  # [N, P]
    touching = (dist < pred_size + centre_size).any(axis=1)
    kept = touching if variant == "jaxmarl" else ~touching
    if not kept.any():
        return np.zeros(2)
    score = dist[:, reference] if variant == "jaxmarl" else dist[:, reference].astype(np.float32)
    # argmax keeps the first of equal scores, as both sources do.
    best = int(np.argmax(np.where(kept, score, -np.inf)))
    force = np.array([x[best], y[best]])
    return force if variant == "jaxmarl" else force.astype(np.float32).astype(np.float64)
