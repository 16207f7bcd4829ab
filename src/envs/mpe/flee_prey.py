"""Scripted prey of cooperative MPE tag: flee from the nearest predator, batched in numpy.

mpe2 integrates each step as ``p <- p + v*dt`` (old ``v``) and then
``v <- v*(1 - damping) + (F/m)*dt`` (clipped to ``max_speed``), so an action chosen now first
moves the prey one step later. The policy therefore scores each of the 5 discrete moves by the
prey's position two integration steps ahead (contact forces ignored), against the predators'
positions two steps ahead under zero control, and keeps the move whose nearest predator is
farthest. Ties go to the lowest action index.

Everything but the speed clip is linear in the inputs (prey offsets and velocities), so
``FleePolicy`` folds that part into one matrix product: the policy costs about ten numpy calls
per batch, whatever B is, which matters because it runs on every env step.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Discrete MPE action index -> unit force direction, as mpe2's SimpleEnv._set_action maps it.
MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])


@dataclass(frozen=True)
class PreyPhysics:
    """The constants of mpe2's integrator that the prey's lookahead needs.

    ``accel`` scales the unit action force, ``max_speed`` (None = unbounded) clips the prey's
    speed, ``dt`` and ``damping`` are the world's, ``mass`` the prey's. ``move_dv [5, 2]`` is
    derived: the velocity change each move adds in one step.
    """

    accel: float
    max_speed: float | None
    dt: float = 0.1
    damping: float = 0.25
    mass: float = 1.0
    move_dv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The dataclass is frozen, so the derived field is set through object.__setattr__.
        object.__setattr__(self, "move_dv", MOVES * (self.accel / self.mass * self.dt))


def move_steps(damped_vel: np.ndarray, phys: PreyPhysics) -> np.ndarray:
    """The velocity-dependent part of the prey's next-but-one position change, per move.

    damped_vel: [B, 2] = ``v*(1-damping)``. Returns [B, 5, 2] float64:
    ``clip(v*(1-damping) + dv_k)*dt``, the distance covered in the second step after taking
    move k now. The clip is mpe2's speed limit, written as the factor
    ``max_speed / max(speed, max_speed)`` so that a zero velocity needs no special case. The
    full two-step displacement is ``v*dt + move_steps(...)[:, k]``.
    """
    next_vel = np.asarray(damped_vel, dtype=np.float64)[:, None, :] + phys.move_dv
    if phys.max_speed is None:
        return next_vel * phys.dt
    speed = np.hypot(next_vel[..., 0], next_vel[..., 1])
    return next_vel * (phys.max_speed * phys.dt / np.maximum(speed, phys.max_speed))[..., None]


class FleePolicy:
    """The flee policy for input rows of a fixed layout: ``features [B, F] -> actions [B]``.

    Each row holds, somewhere, for every predator j the prey's position relative to it
    (2 columns from ``offset_cols[j]``) and its velocity (2 from ``pred_vel_cols[j]``), and once
    the prey's velocity (2 from ``prey_vel_col``). ``matrix [F, 2P + 2]`` maps a row to the
    linear part of the lookahead: per predator ``(p - q_j) + v*dt - w_j*dt*(2 - damping)``
    (prey coasting one step minus the predator's zero-control drift over two; damping only
    slows a predator, so no clip), then the prey's damped velocity ``v*(1 - damping)``.
    """

    def __init__(
        self,
        n_features: int,
        offset_cols: list[int],
        pred_vel_cols: list[int],
        prey_vel_col: int,
        phys: PreyPhysics,
    ) -> None:
        self.phys = phys
        self.n_predators = P = len(offset_cols)
        matrix = np.zeros((n_features, 2 * P + 2))
        for j, (offset_col, vel_col) in enumerate(zip(offset_cols, pred_vel_cols)):
            for d in range(2):
                matrix[offset_col + d, 2 * j + d] += 1.0
                matrix[prey_vel_col + d, 2 * j + d] += phys.dt
                matrix[vel_col + d, 2 * j + d] -= phys.dt * (2.0 - phys.damping)
        for d in range(2):
            matrix[prey_vel_col + d, 2 * P + d] = 1.0 - phys.damping
        self.matrix = matrix

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """features [B, F] (any float dtype) -> the prey's discrete action [B] int64 in [0, 5)."""
        P = self.n_predators
        # ndarray.dot, not @: the matmul gufunc costs about twice as much per call on small arrays.
        linear = features.dot(self.matrix)
        base = linear[:, : 2 * P].reshape(-1, 1, P, 2)
        offsets = base + move_steps(linear[:, 2 * P :], self.phys)[:, :, None, :]
        nearest = np.hypot(offsets[..., 0], offsets[..., 1]).min(axis=2)
        # argmax returns the first maximum, which is the documented lowest-index tie-break.
        return nearest.argmax(axis=1)


def flee_actions(
    prey_offset: np.ndarray, prey_vel: np.ndarray, pred_vel: np.ndarray, phys: PreyPhysics
) -> np.ndarray:
    """The flee policy on plain arrays: the move maximising the nearest-predator distance.

    prey_offset: [B, P, 2] prey position minus each predator's position; prey_vel: [B, 2];
    pred_vel: [B, P, 2]. Returns [B] int64 in [0, 5).
    """
    prey_offset = np.asarray(prey_offset, dtype=np.float64)
    B, P, _ = prey_offset.shape
    # Row layout: offsets (2P), prey velocity (2), predator velocities (2P).
    features = np.concatenate(
        [
            prey_offset.reshape(B, 2 * P),
            np.asarray(prey_vel, dtype=np.float64).reshape(B, 2),
            np.asarray(pred_vel, dtype=np.float64).reshape(B, 2 * P),
        ],
        axis=1,
    )
    offset_cols = [2 * j for j in range(P)]
    pred_vel_cols = [2 * P + 2 + 2 * j for j in range(P)]
    return FleePolicy(4 * P + 2, offset_cols, pred_vel_cols, 2 * P, phys)(features)
