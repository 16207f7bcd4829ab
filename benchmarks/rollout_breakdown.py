"""Where one rollout step goes: microseconds per batch step of each part of EpisodeRunner.run.

Replays the runner's loop (training mode, epsilon-greedy) for --episodes batches of
batch_size_run envs and times each part separately: the env's observations, state and
availability, the two batch writes, the controller's batched forward, action selection, and the
env step (the heuristic enemy included). Prints one table:

    python benchmarks/rollout_breakdown.py --config=qmix --env-config=smax_3m with rnn_hidden_dim=64
"""
from __future__ import annotations

import argparse
import runpy
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from components.episode_buffer import EpisodeBatch  # noqa: E402
from utils.seeding import seed_everything  # noqa: E402
from runs.builder import build_run  # noqa: E402
from utils.config import build_config  # noqa: E402
from utils.logging import Logger, get_console_logger  # noqa: E402


def breakdown(config: dict, episodes: int) -> tuple[dict[str, float], int]:
    """Seconds per part summed over ``episodes`` batches, and the batch steps taken."""
    state = build_run(config, Logger(get_console_logger()), "rollout_breakdown")
    runner, mac = state.runner, state.runner.mac
    env = runner.env
    seconds: dict[str, float] = {}

    def timed(part: str, fn):
        start = time.perf_counter()
        out = fn()
        seconds[part] = seconds.get(part, 0.0) + time.perf_counter() - start
        return out

    steps = 0
    for episode in range(episodes):
        batch = EpisodeBatch(runner.scheme, runner.groups, env.batch_size, runner.episode_limit + 1,
                             preprocess=runner.preprocess)
        env.reset(seed=episode)
        mac.init_hidden(env.batch_size)
        active = np.ones(env.batch_size, dtype=bool)
        t = 0
        while active.any():
            obs, world_state = timed("get_obs", env.get_obs), timed("get_state", env.get_state)
            avail = timed("get_avail_actions", env.get_avail_actions)
            timed("batch write (obs)", lambda: batch.update({"state": world_state, "obs": obs, "avail_actions": avail}, ts=t))
            with torch.no_grad():
                actions = timed("forward + select", lambda: mac.select_actions(batch, t_ep=t, t_env=0)).numpy()
            reward, terminated, _ = timed("env.step", lambda: env.step(actions))
            timed("batch write (step)", lambda: batch.update(
                {"actions": actions, "reward": reward, "terminated": terminated, "filled": active}, ts=t))
            active &= ~terminated
            steps += 1
            t += 1
    runner.close_env()
    return seconds, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="qmix")
    parser.add_argument("--env-config", default="smax_3m")
    parser.add_argument("--episodes", type=int, default=40, help="batches of batch_size_run episodes")
    parser.add_argument("overrides", nargs="*", help="'with' then key=value config overrides")
    cli = parser.parse_args()
    overrides = [o for o in cli.overrides if o != "with"]
    with tempfile.TemporaryDirectory() as results:
        config = build_config(cli.config, cli.env_config, ["use_tensorboard=False", f"local_results_path={results}",
                                                          *overrides])
        torch.set_num_threads(config["torch_threads"])
        seed_everything(config["seed"])
        seconds, steps = breakdown(config, cli.episodes)
    total = sum(seconds.values())
    print(f"\n{cli.config} on {cli.env_config}, {config['batch_size_run']} envs, hidden {config['rnn_hidden_dim']}: "
          f"{steps} batch steps")
    print(f"{'part':<20} {'us / batch step':>16} {'share':>7}")
    for part, value in seconds.items():
        print(f"{part:<20} {1e6 * value / steps:>16.1f} {value / total:>7.1%}")
    print(f"{'total':<20} {1e6 * total / steps:>16.1f}")


if __name__ == "__main__":
    main()
