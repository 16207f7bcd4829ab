"""Cooperative navigation: mpe2's ``simple_spread_v3`` as a batch env (``MPESpreadEnv``)."""
from __future__ import annotations

from typing import Any

from mpe2 import simple_spread_v3
from pettingzoo import ParallelEnv

from envs.mpe.batch_env import MPEBatchEnv, parallel_env_fn
from envs.mpe.observe_once import ObserveOncePerWorldState
from envs.multiagentenv import check_int, reject_unknown_env_args


class _SpreadRaw(ObserveOncePerWorldState, simple_spread_v3.raw_env):
    """mpe2's ``simple_spread_v3`` AEC env; each world state's observations are computed once.

    Its contact forces stay mpe2's: only its 3 agent pairs collide (landmarks do not), and for
    the other 12 pairs mpe2 returns at once, so ``contact_forces`` would gain about 3 µs a step.
    """


spread_parallel_env = parallel_env_fn(_SpreadRaw)


class MPESpreadEnv(MPEBatchEnv):
    """Cooperative navigation, mpe2 ``simple_spread_v3`` with discrete actions.

    N agents cover N landmarks. obs [B, N, 6N] (18 for N = 3), state [B, N*obs] (54, =
    PettingZoo ``state()``), team reward = sum of the N agents' rewards. Episodes last
    ``max_cycles`` steps and end by truncation; spread has no notion of winning, so ``info``
    has no ``won``.
    """

    def __init__(
        self,
        batch_size: int,
        n_agents: int = 3,
        local_ratio: float = 0.5,
        max_cycles: int = 25,
        **unknown: Any,
    ) -> None:
        reject_unknown_env_args(type(self).__name__, unknown, ["n_agents", "local_ratio", "max_cycles"])
        n_agents = check_int("n_agents", n_agents, 1)
        max_cycles = check_int("max_cycles", max_cycles, 1)
        if not 0.0 <= float(local_ratio) <= 1.0:
            raise ValueError(f"local_ratio must lie in [0, 1], got {local_ratio!r}")
        self.local_ratio = float(local_ratio)

        def make() -> ParallelEnv:
            return spread_parallel_env(
                N=n_agents,
                local_ratio=self.local_ratio,
                max_cycles=max_cycles,
                continuous_actions=False,
            )

        super().__init__(batch_size, max_cycles, make, n_learners=n_agents)
