"""mpe_facmac_tag's team return under team_reward "predators" and "all_agents", side by side.

    .venv/bin/python benchmarks/facmac_tag_team_reward.py  # --episodes 2000 --seed 0 --variant jaxmarl

For random and chaser predators (as in benchmarks/compare_facmac_tag.py) and episodes of 25 and
26 steps, each team_reward plays the same seeded episodes (the reward does not steer anything,
so both see the same trajectories): mean +- standard error of the return, the prey's boundary
penalty per episode (20 per contact minus the all_agents return), the share of episodes with a
penalty, and the per-episode correlation of the two returns.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

import numpy as np

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py
from compare_facmac_tag import chaser_moves  # noqa: E402
from envs.mpe.facmac_tag import N_PREDATORS, MPEFacmacTagEnv  # noqa: E402


def returns(team_reward: str, policy: str, steps: int, episodes: int, seed: int, variant: str,
            batch_size: int = 100) -> np.ndarray:
    """Team return of each of ``episodes`` seeded episodes [episodes]."""
    env = MPEFacmacTagEnv(batch_size=batch_size, variant=variant, team_reward=team_reward, max_cycles=steps)
    rng = np.random.default_rng(seed)
    out = []
    for start in range(0, episodes, batch_size):
        env.reset(seed=seed + start)
        worlds = [e.unwrapped.world for e in env.envs]
        ret = np.zeros(batch_size)
        for _ in range(steps):
            if policy == "random":
                actions = rng.integers(0, 5, size=(batch_size, N_PREDATORS))
            else:
                pos = np.array([[a.state.p_pos for a in w.agents] for w in worlds])
                actions = chaser_moves(pos[:, N_PREDATORS:] - pos[:, :N_PREDATORS])
            ret += env.step(actions)[0]
        out.append(ret)
    return np.concatenate(out)[:episodes]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variant", default="jaxmarl", choices=["jaxmarl", "facmac"])
    args = parser.parse_args()
    print("| policy | steps | predators | all_agents | prey penalty | episodes with a penalty | correlation |")
    print("|---|---|---|---|---|---|---|")
    for policy in ("random", "chaser"):
        for steps in (25, 26):
            predators, everyone = (returns(r, policy, steps, args.episodes, args.seed, args.variant)
                                   for r in ("predators", "all_agents"))
            penalty = 20 * predators / 30 - everyone

            def cell(x: np.ndarray) -> str:
                return f"{x.mean():.4g} ± {x.std(ddof=1) / np.sqrt(len(x)):.2g}"

            print(f"| {policy} | {steps} | {cell(predators)} | {cell(everyone)} | {cell(penalty)} |"
                  f" {np.mean(penalty > 1e-9):.3f} | {np.corrcoef(predators, everyone)[0, 1]:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
