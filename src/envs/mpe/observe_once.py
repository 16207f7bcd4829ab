"""A mixin for mpe2 AEC envs: every agent's observation is computed once per world state.

PettingZoo's ``aec_to_parallel_wrapper.step`` asks for each agent's observation twice between
two world steps: through ``last()`` before the agent acts, and again for the returned dict. The
world changes only in ``reset`` and in ``_execute_world_step``, so the observations of one
world state are computed on the first request and handed out as copies until the next change.
"""
from __future__ import annotations

from typing import Any

import numpy as np


class ObserveOncePerWorldState:
    """Put before ``mpe2``'s ``SimpleEnv`` (or a subclass) in the bases; ``observe`` keeps its
    meaning: a fresh float32 array of the agent's observation of the current world state."""

    _observed: dict[str, np.ndarray] | None = None

    def _observe_all(self) -> dict[str, np.ndarray]:
        """Every agent's observation ``{name: [obs_dim] float32}`` of the current world state."""
        return {name: super(ObserveOncePerWorldState, self).observe(name) for name in self.possible_agents}

    def observe(self, agent: str) -> np.ndarray:
        if self._observed is None:
            self._observed = self._observe_all()
        return self._observed[agent].copy()

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        self._observed = None
        super().reset(seed=seed, options=options)

    def _execute_world_step(self) -> None:
        super()._execute_world_step()
        self._observed = None
