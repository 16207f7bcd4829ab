"""The SMAX world state: one dataclass of numpy arrays with a leading batch axis B."""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

# field -> its shape in symbols (B envs, N units)
_SHAPES: dict[str, tuple[str, ...]] = {
    "unit_positions": ("B", "N", "2"),
    "unit_alive": ("B", "N"),
    "unit_teams": ("B", "N"),
    "unit_health": ("B", "N"),
    "unit_types": ("B", "N"),
    "unit_weapon_cooldowns": ("B", "N"),
    "prev_movement_actions": ("B", "N", "2"),
    "prev_attack_actions": ("B", "N"),
    "prev_actions": ("B", "N"),
    "step": ("B",),
    "done": ("B",),
}
# field -> the dtype the compiled kernels read
_DTYPES: dict[str, type] = {
    "unit_positions": np.float32,
    "unit_alive": np.bool_,
    "unit_teams": np.float32,
    "unit_health": np.float32,
    "unit_types": np.uint8,
    "unit_weapon_cooldowns": np.float32,
    "prev_movement_actions": np.float32,
    "prev_attack_actions": np.int32,
    "prev_actions": np.int32,
    "step": np.int32,
    "done": np.bool_,
}


@dataclass
class SMAXState:
    """B SMAX worlds of N units each; allies at unit indices 0..n_allies-1, then enemies.

    unit_positions: [B, N, 2] float32      unit_alive: [B, N] bool
    unit_teams: [B, N] float32 (0 ally, 1 enemy)
    unit_health: [B, N] float32            unit_types: [B, N] uint8 (codes of scenarios.UNIT_TYPE_NAMES)
    unit_weapon_cooldowns: [B, N] float32 (seconds, never floored, can be very negative)
    prev_movement_actions: [B, N, 2] float32 (decoded movement vector of the last step)
    prev_attack_actions: [B, N] int32 (raw action index if the last action was an attack, else 0)
    prev_actions: [B, N] int32 (the raw last action index, moves included; 0 after a reset: the
        field of jaxmarl 0.0.2's state, which its observations read)
    step: [B] int32 (env steps taken)      done: [B] bool

    Treat a state as immutable: ``SMAXWorld.step`` returns fresh arrays except ``unit_teams``
    and ``unit_types``, which successive states share.
    """

    unit_positions: np.ndarray
    unit_alive: np.ndarray
    unit_teams: np.ndarray
    unit_health: np.ndarray
    unit_types: np.ndarray
    unit_weapon_cooldowns: np.ndarray
    prev_movement_actions: np.ndarray
    prev_attack_actions: np.ndarray
    prev_actions: np.ndarray
    step: np.ndarray
    done: np.ndarray

    @property
    def batch_size(self) -> int:
        return int(self.done.shape[0])

    def validate(self, num_units: int) -> int:
        """Check every field's shape against [B, N(, 2)] and return B; ValueError naming the field."""
        if not isinstance(self.done, np.ndarray) or self.done.ndim != 1:
            raise ValueError(f"SMAXState.done must be a [B] array, got {np.shape(self.done)}")
        sizes = {"B": self.done.shape[0], "N": num_units, "2": 2}
        for name, symbols in _SHAPES.items():
            value = getattr(self, name)
            expected = tuple(sizes[s] for s in symbols)
            if not isinstance(value, np.ndarray) or value.shape != expected:
                raise ValueError(
                    f"SMAXState.{name} must have shape {expected} ([{', '.join(symbols)}] with "
                    f"N={num_units}), got {np.shape(value)}"
                )
        return sizes["B"]

    def canonical(self) -> SMAXState:
        """This state with every field a C-contiguous array of its documented dtype (the
        fields already so are shared, not copied), as the compiled kernels read it."""
        return replace(self, **{name: np.ascontiguousarray(getattr(self, name), dtype=dtype)
                                for name, dtype in _DTYPES.items()})

    def copy(self) -> SMAXState:
        return replace(self, **{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def index(self, envs: int | slice | np.ndarray) -> SMAXState:
        """The sub-batch ``envs``; an int keeps a batch axis of 1."""
        if isinstance(envs, (int, np.integer)):
            envs = slice(int(envs), int(envs) + 1)
        return replace(self, **{f.name: getattr(self, f.name)[envs] for f in fields(self)})

    def restore(self, keep: np.ndarray, other: SMAXState) -> None:
        """In place: take ``other``'s values for the envs where ``keep [B]`` is True.

        Fields that ``self`` shares with ``other`` (the same array) are left alone.
        """
        for f in fields(self):
            mine, theirs = getattr(self, f.name), getattr(other, f.name)
            if mine is not theirs:
                np.copyto(mine, theirs, where=keep.reshape(keep.shape + (1,) * (mine.ndim - 1)))
