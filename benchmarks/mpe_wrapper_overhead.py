"""Overhead of the batched MPE wrappers over raw PettingZoo parallel-env stepping.

Raw: B mpe2 parallel envs stepped in a Python loop with random discrete actions for every
PettingZoo agent (the tag prey included), each env reset when it ends. Wrapper: MPESpreadEnv /
MPETagEnv with random learner actions, reading get_obs, get_state and get_avail_actions after
every step as a runner does, reset when the batch ends. Both are timed per whole 25-step
episode in process CPU time (so that other jobs time-slicing the same cores do not count), raw
and wrapper episodes alternate (both sides see the same conditions), and the fastest episode of
each side is kept (interference only ever slows an episode down). Steps/s are per CPU second.

Usage (from the repository root): python benchmarks/mpe_wrapper_overhead.py [--steps 6000]
"""
from __future__ import annotations

import argparse
import os
import runpy
import time
from pathlib import Path

import numpy as np

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from mpe2 import simple_spread_v3, simple_tag_v3  # noqa: E402
from pettingzoo import ParallelEnv  # noqa: E402

from envs.mpe import MPESpreadEnv, MPETagEnv  # noqa: E402
from envs.multiagentenv import MultiAgentEnv  # noqa: E402

TASKS = {
    "spread": (simple_spread_v3, MPESpreadEnv),
    "tag": (simple_tag_v3, MPETagEnv),
}
EPISODE = 25


def raw_episode(envs: list[ParallelEnv], names: list[str], rng: np.random.Generator) -> float:
    """CPU seconds for one 25-step episode of B raw PettingZoo envs, their resets included."""
    start = time.process_time()
    for _ in range(EPISODE):
        rows = rng.integers(0, 5, size=(len(envs), len(names))).tolist()
        for env, row in zip(envs, rows):
            env.step(dict(zip(names, row)))
            if not env.agents:
                env.reset()
    return time.process_time() - start


def wrapper_episode(env: MultiAgentEnv, rng: np.random.Generator) -> float:
    """CPU seconds for one 25-step episode of the batched wrapper, the batch reset included."""
    shape = (env.batch_size, env.n_agents)
    start = time.process_time()
    for _ in range(EPISODE):
        env.step(rng.integers(0, 5, size=shape))
        env.get_obs()
        env.get_state()
        env.get_avail_actions()
    env.reset()
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6000, help="env steps timed per side and row")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 8, 32])
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    load_before = os.getloadavg()[0]
    print("| task | B | raw env steps/s | wrapper env steps/s | overhead % |")
    print("|---|---|---|---|---|")
    for task, (module, env_cls) in TASKS.items():
        for batch_size in args.batch_sizes:
            envs = [
                module.parallel_env(max_cycles=EPISODE, continuous_actions=False) for _ in range(batch_size)
            ]
            for b, raw_env in enumerate(envs):
                raw_env.reset(seed=b)
            names = list(envs[0].possible_agents)
            env = env_cls(batch_size=batch_size)
            env.reset(seed=0)
            raw_episode(envs, names, rng)
            wrapper_episode(env, rng)
            raw, wrapped = [], []
            for _ in range(max(3, round(args.steps / (batch_size * EPISODE)))):
                raw.append(raw_episode(envs, names, rng))
                wrapped.append(wrapper_episode(env, rng))
            steps = batch_size * EPISODE
            overhead = 100.0 * (min(wrapped) / min(raw) - 1.0)
            print(
                f"| {task} | {batch_size} | {steps / min(raw):,.0f} | {steps / min(wrapped):,.0f} "
                f"| {overhead:+.1f} |",
                flush=True,
            )
            env.close()
    load_after = os.getloadavg()[0]
    cpus = os.cpu_count()
    print(f"\nload average (1 min) before / after: {load_before:.1f} / {load_after:.1f} ({cpus} CPUs)")


if __name__ == "__main__":
    main()
