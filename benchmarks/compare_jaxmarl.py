"""Env steps per second: JaxMARL's jitted HeuristicEnemySMAX next to this project's compiled SMAXEnv.

Needs ``jaxmarl`` (which pulls jax); keep it out of the project venv. Run it with the JaxMARL
venv's python; the project side runs in a subprocess with the project's python (``--ours-python``,
default ``.venv/bin/python``), since the two need different packages:

    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install "jaxmarl==0.2.0" "jax[cpu]"
    OMP_NUM_THREADS=1 /tmp/jaxvenv/bin/python benchmarks/compare_jaxmarl.py            # from the repo root

Cells (map, B): default 3m at B=8 and 64, 27m_vs_30m at B=8. Both sides run the heuristic
enemy inside the env and uniformly random valid ally actions. One env step is one env of the
batch advanced one step, plus the observations, world state and avail mask of the new state; a
batch step counts B env steps. Wall-clock time on both sides (JAX runs its own threads).

* JaxMARL, "jit step": ``jax.jit(jax.vmap(step))`` called once per batch step from Python
  (sample actions from the avail mask, ``env.step`` with its auto-reset, ``get_avail_actions``),
  blocking on the result each call; the way a PyTorch runner would drive it.
* JaxMARL, "jit scan": the same step rolled ``--scan-steps`` times inside one ``lax.scan``
  (no Python per step: JAX's best case).
* ours: ``benchmarks/smax_throughput.py --clock wall`` (``SMAXEnv.step`` + ``get_obs`` +
  ``get_state`` + ``get_avail_actions``, whole-batch resets not counted, kernels warm).

The machine may be shared, so the cells are measured ``--rounds`` times, alternating JaxMARL and
ours, and each column reports its median; the ratio is of the medians. Besides wall-clock rates
the table gives steps per CPU second (the process's CPU time, all its threads): on a busy
machine a multi-threaded JAX process gets a larger share of the cores than our single thread, so
the wall-clock ratio then understates us and the CPU-time ratio is the fair one. Compile time (the first
two calls of each jitted function, see prepare_jaxmarl) is excluded and printed separately.
Without jaxmarl the script prints how to install it and exits 0.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ('jaxmarl is not importable. Install it in a separate venv, e.g.\n'
           '    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install "jaxmarl==0.2.0" "jax[cpu]"\n'
           'and run this script with /tmp/jaxvenv/bin/python (the project needs only numpy and numba).')
DEFAULT_CELLS = ["3m:8", "3m:64", "27m_vs_30m:8"]


def measure_ours(python: str, map_name: str, batch_size: int, seconds: float) -> dict[str, float]:
    """``{"wall": steps/s, "process": steps per CPU second}`` of the project's SMAXEnv, measured
    by smax_throughput.py in ``python``."""
    command = [python, str(ROOT / "benchmarks" / "smax_throughput.py"), "--maps", map_name, "--batch-sizes",
               str(batch_size), "--seconds", str(seconds), "--clock", "wall", "--json"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(command, check=True, capture_output=True, text=True, env=env).stdout
    return json.loads(out)[map_name][str(batch_size)]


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


def prepare_jaxmarl(map_name: str, batch_size: int, scan_steps: int, seed: int = 0):
    """Compile JaxMARL's step and scan for one cell; returns ``(run, compile_step, compile_scan)``
    where ``run(min_seconds)`` reuses the compiled code and returns the jit step and jit scan
    rates per wall second and per CPU second (``step_wall``, ``step_cpu``, ``scan_wall``, ``scan_cpu``)."""
    jax, reset, step_batch, scan_batch = jaxmarl_functions(map_name, batch_size, scan_steps)
    key = jax.random.PRNGKey(seed)
    key, k = jax.random.split(key)
    t0 = time.perf_counter()
    carry = jax.block_until_ready(reset(jax.random.split(k, batch_size)))
    # two warm-up calls: the state that reset returns has weakly typed leaves, the one that
    # step returns does not, so the second call compiles again
    for _ in range(2):
        key, k = jax.random.split(key)
        carry = jax.block_until_ready(step_batch(jax.random.split(k, batch_size), *carry))[:2]
    compile_step = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(2):
        key, k = jax.random.split(key)
        carry = jax.block_until_ready(scan_batch(k, *carry))[:2]
    compile_scan = time.perf_counter() - t0
    holder = {"key": key, "carry": carry}

    def timed(call, steps_per_call: int, min_seconds: float) -> tuple[float, float]:
        """(steps per wall second, steps per CPU second of this process, all its threads)."""
        steps, wall, cpu = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - wall < min_seconds:
            call()
            steps += steps_per_call
        return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)

    def one_step() -> None:
        key, k = jax.random.split(holder["key"])
        holder["key"] = key
        holder["carry"] = jax.block_until_ready(step_batch(jax.random.split(k, batch_size), *holder["carry"]))[:2]

    def one_scan() -> None:
        key, k = jax.random.split(holder["key"])
        holder["key"] = key
        holder["carry"] = jax.block_until_ready(scan_batch(k, *holder["carry"]))[:2]

    def run(min_seconds: float) -> dict[str, float]:
        step_wall, step_cpu = timed(one_step, batch_size, min_seconds)
        scan_wall, scan_cpu = timed(one_scan, batch_size * scan_steps, min_seconds)
        return {"step_wall": step_wall, "step_cpu": step_cpu, "scan_wall": scan_wall, "scan_cpu": scan_cpu}

    return run, compile_step, compile_scan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cells", nargs="+", default=DEFAULT_CELLS, help="map:batch_size pairs")
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum measured time per cell and round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating measurements per cell")
    parser.add_argument("--scan-steps", type=int, default=100, help="steps per lax.scan call")
    parser.add_argument("--ours-python", default=str(ROOT / ".venv" / "bin" / "python"),
                        help="the project's python (with numba) that measures our side")
    args = parser.parse_args()
    try:
        import jax
        import jaxmarl  # noqa: F401  (only its availability is tested here)
    except ImportError:
        print(INSTALL)
        sys.exit(0)
    from importlib.metadata import version
    print(f"jaxmarl {version('jaxmarl')}, jax {jax.__version__} ({jax.default_backend()}), wall clock, "
          f">= {args.seconds:g} s per cell and round, median of {args.rounds} alternating rounds, "
          f"load {os.getloadavg()[0]:.2f} at start")
    print("| map | B | JaxMARL jit step | JaxMARL jit scan | ours | ours / jit step | ours / jit scan "
          "| JaxMARL jit scan per CPU s | ours per CPU s | ours / jit scan per CPU s "
          "| compile step + reset (s) | compile scan (s) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for cell in args.cells:
        map_name, batch = cell.split(":")
        batch_size = int(batch)
        jax_rates, our_rates = [], []
        run, compile_step, compile_scan = prepare_jaxmarl(map_name, batch_size, args.scan_steps)
        for _ in range(args.rounds):
            jax_rates.append(run(args.seconds))
            our_rates.append(measure_ours(args.ours_python, map_name, batch_size, args.seconds))
        jx = {k: statistics.median(r[k] for r in jax_rates) for k in jax_rates[0]}
        ours = {k: statistics.median(r[k] for r in our_rates) for k in our_rates[0]}
        print(f"| {map_name} | {batch_size} | {jx['step_wall']:,.0f} | {jx['scan_wall']:,.0f} | {ours['wall']:,.0f} "
              f"| {ours['wall'] / jx['step_wall']:.2f} | {ours['wall'] / jx['scan_wall']:.2f} "
              f"| {jx['scan_cpu']:,.0f} | {ours['process']:,.0f} | {ours['process'] / jx['scan_cpu']:.2f} "
              f"| {compile_step:.1f} | {compile_scan:.1f} | {os.getloadavg()[0]:.2f} |", flush=True)

if __name__ == "__main__":
    main()
