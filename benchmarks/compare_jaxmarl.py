"""Env steps per second: JaxMARL's jitted HeuristicEnemySMAX next to this project's SMAXEnv.

Needs ``jaxmarl`` (which pulls jax); keep it out of the project venv:

    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install jaxmarl "jax[cpu]"
    /tmp/jaxvenv/bin/python benchmarks/compare_jaxmarl.py            # from the repo root

Both sides run the same maps at the same batch size (default 3m and 27m_vs_30m, B=8), with
the heuristic enemy inside the env and uniformly random valid ally actions. One env step is
one env of the batch advanced one step, plus the observations, world state and avail mask of
the new state; a batch step counts B env steps. Wall-clock time (JAX runs its own threads).

* JaxMARL, "jit step": ``jax.jit(jax.vmap(step))`` called once per batch step from Python
  (sample actions from the avail mask, ``env.step`` with its auto-reset, ``get_avail_actions``),
  blocking on the result each call; the way a PyTorch runner would drive it.
* JaxMARL, "jit scan": the same step rolled ``--scan-steps`` times inside one ``lax.scan``
  (no Python per step: JAX's best case).
* ours: ``SMAXEnv.step`` + ``get_obs`` + ``get_state`` + ``get_avail_actions``; when an
  episode of the batch ends the whole batch is reset (the reset time is counted).

Compile time (the first two calls of each jitted function, see measure_jaxmarl) is excluded from the rates and printed
separately. Without jaxmarl the script prints how to install it and exits 0.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from envs.smax.smax_env import SMAXEnv  # noqa: E402

INSTALL = ('jaxmarl is not importable. Install it in a separate venv, e.g.\n'
           '    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install jaxmarl "jax[cpu]"\n'
           'and run this script with /tmp/jaxvenv/bin/python (the project needs only numpy).')


def measure_ours(map_name: str, batch_size: int, min_seconds: float, seed: int = 0) -> float:
    env = SMAXEnv(batch_size=batch_size, map_name=map_name)
    rng = np.random.default_rng(seed)
    env.reset(seed)
    steps, episode = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < min_seconds:
        avail = env.get_avail_actions()
        actions = (rng.random(avail.shape, dtype=np.float32) * avail).argmax(axis=-1)
        _, terminated, _ = env.step(actions)
        env.get_obs()
        env.get_state()
        steps += batch_size
        if terminated.any():
            episode += 1
            env.reset(seed + episode)
    return steps / (time.perf_counter() - start)


def jaxmarl_functions(map_name: str, batch_size: int, scan_steps: int):
    import jax
    import jax.numpy as jnp
    from jaxmarl.environments.smax import HeuristicEnemySMAX, map_name_to_scenario

    env = HeuristicEnemySMAX(scenario=map_name_to_scenario(map_name))
    agents = env.agents

    def one_step(key, state, avail):
        key_act, key_step = jax.random.split(key)
        keys = jax.random.split(key_act, len(agents))
        actions = {a: jax.random.categorical(keys[i], jnp.log(avail[i])) for i, a in enumerate(agents)}
        obs, state, _, _, _ = env.step(key_step, state, actions)
        avail_d = env.get_avail_actions(state)
        avail = jnp.stack([avail_d[a] for a in agents]).astype(jnp.float32)
        return state, avail, obs

    def reset(key):
        _, state = env.reset(key)
        avail_d = env.get_avail_actions(state)
        return state, jnp.stack([avail_d[a] for a in agents]).astype(jnp.float32)

    vstep = jax.vmap(one_step)

    def step_batch(keys, state, avail):
        state, avail, obs = vstep(keys, state, avail)
        return state, avail, obs

    def scan_batch(key, state, avail):
        def body(carry, k):
            state, avail = carry
            state, avail, obs = vstep(jax.random.split(k, batch_size), state, avail)
            return (state, avail), obs["world_state"][:, 0]
        (state, avail), ws = jax.lax.scan(body, (state, avail), jax.random.split(key, scan_steps))
        return state, avail, ws

    return jax, jax.jit(jax.vmap(reset)), jax.jit(step_batch), jax.jit(scan_batch)


def measure_jaxmarl(map_name: str, batch_size: int, min_seconds: float, scan_steps: int, seed: int = 0):
    jax, reset, step_batch, scan_batch = jaxmarl_functions(map_name, batch_size, scan_steps)
    key = jax.random.PRNGKey(seed)
    key, k = jax.random.split(key)
    t0 = time.perf_counter()
    state, avail = jax.block_until_ready(reset(jax.random.split(k, batch_size)))
    # two warm-up calls: the state that reset returns has weakly typed leaves, the one that
    # step returns does not, so the second call compiles again
    for _ in range(2):
        key, k = jax.random.split(key)
        state, avail, obs = jax.block_until_ready(step_batch(jax.random.split(k, batch_size), state, avail))
    compile_step = time.perf_counter() - t0
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < min_seconds:
        key, k = jax.random.split(key)
        state, avail, obs = jax.block_until_ready(step_batch(jax.random.split(k, batch_size), state, avail))
        steps += batch_size
    rate_step = steps / (time.perf_counter() - start)

    t0 = time.perf_counter()
    for _ in range(2):
        key, k = jax.random.split(key)
        state, avail, _ = jax.block_until_ready(scan_batch(k, state, avail))
    compile_scan = time.perf_counter() - t0
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < min_seconds:
        key, k = jax.random.split(key)
        state, avail, _ = jax.block_until_ready(scan_batch(k, state, avail))
        steps += batch_size * scan_steps
    rate_scan = steps / (time.perf_counter() - start)
    return rate_step, rate_scan, compile_step, compile_scan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["3m", "27m_vs_30m"])
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum measured time per cell")
    parser.add_argument("--scan-steps", type=int, default=100, help="steps per lax.scan call")
    args = parser.parse_args()
    try:
        import jax
        import jaxmarl  # noqa: F401  (only its availability is tested here)
    except ImportError:
        print(INSTALL)
        sys.exit(0)
    from importlib.metadata import version
    print(f"jaxmarl {version('jaxmarl')}, jax {jax.__version__} ({jax.default_backend()}), numpy {np.__version__}, "
          f"B={args.batch_size}, wall clock, >= {args.seconds:g} s per cell")
    print("| map | JaxMARL jit step (steps/s) | JaxMARL jit scan (steps/s) | ours (steps/s) "
          "| ours / jit step | ours / jit scan | compile step + reset (s) | compile scan (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for map_name in args.maps:
        rate_step, rate_scan, c_step, c_scan = measure_jaxmarl(map_name, args.batch_size, args.seconds, args.scan_steps)
        ours = measure_ours(map_name, args.batch_size, args.seconds)
        print(f"| {map_name} | {rate_step:,.0f} | {rate_scan:,.0f} | {ours:,.0f} | {ours / rate_step:.2f} "
              f"| {ours / rate_scan:.2f} | {c_step:.1f} | {c_scan:.1f} |", flush=True)


if __name__ == "__main__":
    main()
