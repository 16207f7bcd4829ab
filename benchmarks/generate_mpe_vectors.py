"""Reference vectors of the MPE tasks from their sources' own code -> tests/envs/mpe/data/*.json.

Three sources, each run by this file in its own interpreter (``--side``) and handed back as JSON:

* ``fork``: corentinartaud/jaxmarl, branch ``simple_facmac_discrete`` (7e3cb2d, 2024-05), the
  code the paper's Tag ran on: ``SimpleFacmacMPE(1, 3, 2, view_radius=1.5, score_function="min",
  action_type="Discrete")`` (its ``mpe_facmac.yaml``) inside its own ``CTRolloutManager(LogWrapper
  (env))`` for the pipeline's team reward, global state and 20-entry observations; and its
  ``SimpleSpreadMPE`` (JaxMARL 0.0.2's, to say whether 0.0.2 differs from 0.2.0). Its modules are
  imported from a temporary package of the few files they need (its ``jaxmarl/__init__`` imports
  every env of 2024, some of which no longer import), which the driver lays out and puts at the
  head of the side's ``PYTHONPATH``; ``jax.tree_map``, gone from today's jax, is aliased to
  ``jax.tree_util.tree_map``.
* ``jaxmarl``: jaxmarl 0.2.0 from PyPI: ``SimpleSpreadMPE`` (the spread vectors) and, as a
  cross-check of the fork, ``SimpleFacmacMPE`` on the same inputs (it takes the moves one-hot:
  its facmac env is continuous-only, and the one-hot of move k is move k's force).
* ``facmac``: oxwhirl/facmac's particle env (``Particle`` over ``continuous_pred_prey_3a``, its
  ``particle.yaml``: episode_limit 25, view radius 1.5, score "min"), plain numpy. Its env module
  imports gym for space classes only (and ``gym.spaces.prng``, which no installable gym has), so
  a stub ``gym`` with those names stands in; the world, scenario and step are FACMAC's.

The jax sides run with ``jax_enable_x64``, so the references are float64 (JaxMARL's training
runs were float32: the same arithmetic, rounded more). Every episode is stepped with
``step_env`` (no auto-reset) for as long as the source's episode lasts: JaxMARL 26 steps (done
when the pre-step counter reaches ``max_steps`` = 25), FACMAC 25 (``episode_limit``). Tag: one
episode from the source's reset with chasers (each predator moves along the larger axis of its
offset to the prey), one from ``BOUNDARY_START`` with 30 % of the moves random; the network's
prey action, which JaxMARL ignores, is random. Spread: random moves, from JaxMARL's reset and
from ``CROWDED_START``. Per step: the moves, every agent's observation (8 significant digits;
each starts with the agent's own velocity and position), every agent's reward, the team reward
and the end flag. The prey's force of every step is recorded (JaxMARL:
``_prey_policy`` with the step's key, as ``step_env`` calls it; FACMAC: its ``prey_policy``), so
a test can replay the trajectory without the sources' random streams; for a few states the
prey's uniforms are recorded too, to test the prey policy itself.

    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install "jaxmarl==0.2.0" "jax[cpu]"
    git clone -b simple_facmac_discrete https://github.com/corentinartaud/jaxmarl /tmp/fork_jaxmarl
    git clone https://github.com/oxwhirl/facmac /tmp/facmac_src
    .venv/bin/python benchmarks/generate_mpe_vectors.py --jax-python /tmp/jaxvenv/bin/python \\
        --fork-src /tmp/fork_jaxmarl --facmac-src /tmp/facmac_src

It writes ``mpe_facmac_tag_jaxmarl.json`` (from the fork), ``mpe_facmac_tag_facmac.json`` and
``mpe_spread_jaxmarl.json`` (from 0.2.0) under ``--out-dir`` (default ``tests/envs/mpe/data``) and
prints how far the fork and 0.2.0 are apart on the same inputs.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# Discrete move k -> unit direction, mpe2's and JaxMARL's order (no-op, -x, +x, -y, +y).
MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
N_PREDATORS = 3
# Hand-placed start of the second Tag episode: the prey at x = 0.93 (boundary penalty 0.3) with
# predators around it, so contacts, the penalty and the prey's push against the wall all occur.
# Rows: predators, prey, landmarks.
BOUNDARY_START = [[0.78, -0.3], [0.8, 0.1], [0.55, -0.55], [0.93, -0.18], [-0.4, 0.5], [0.3, 0.75]]
# Spread's second episode starts crowded: agents 0-1 and 0-2 overlap (radius 0.15), with the
# landmarks far: collisions and the distance term both change along the episode.
CROWDED_START = [[0.0, 0.0], [0.2, 0.05], [0.1, -0.2], [0.6, 0.5], [-0.7, 0.3], [0.2, -0.9]]
PREY_DRAW_STEPS = (0, 6)  # steps of each Tag episode whose prey uniforms are recorded
OBS_DIGITS = 8  # significant digits of stored observations: float32 needs 7-8


def chaser_moves(offsets: np.ndarray) -> np.ndarray:
    """offsets [P, 2] prey minus predator -> the move along the larger axis of each [P]."""
    along_x = np.abs(offsets[:, 0]) >= np.abs(offsets[:, 1])
    return np.where(along_x, np.where(offsets[:, 0] > 0, 2, 1), np.where(offsets[:, 1] > 0, 4, 3))


def predator_moves(rng: np.random.Generator, pos: np.ndarray, epsilon: float) -> np.ndarray:
    """The chaser's moves [3], each replaced by a uniform move with probability ``epsilon``."""
    moves = chaser_moves(pos[N_PREDATORS] - pos[:N_PREDATORS])
    return np.where(rng.random(N_PREDATORS) < epsilon, rng.integers(0, 5, N_PREDATORS), moves)


def rounded(x: Any, digits: int = 12) -> Any:
    """Nested lists of floats with ``digits`` significant digits (JSON stays small)."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        return float(f"{float(arr):.{digits}g}")
    return [rounded(v, digits) for v in arr]


def exact(x: Any) -> Any:
    """Nested lists of floats that parse back to the same float64."""
    return np.asarray(x, dtype=np.float64).tolist()


# ---------------------------------------------------------------------------------------- jax


def fork_tree(fork_src: str, tree: Path) -> None:
    """The fork's MPE files only, as package ``jaxmarl`` under ``tree`` (see the module docstring)."""
    src = Path(fork_src) / "jaxmarl"
    for package in ("jaxmarl", "jaxmarl/environments", "jaxmarl/environments/mpe", "jaxmarl/wrappers"):
        (tree / package).mkdir(parents=True, exist_ok=True)
        (tree / package / "__init__.py").write_text("")
    for name in ("environments/multi_agent_env.py", "environments/spaces.py", "environments/mpe/simple.py",
                 "environments/mpe/simple_facmac.py", "environments/mpe/simple_spread.py",
                 "environments/mpe/default_params.py", "wrappers/baselines.py"):
        os.symlink(src / name, tree / "jaxmarl" / name)


def jax_side(side: str) -> dict[str, Any]:
    """The fork's references (its ``jaxmarl``, laid out by ``fork_tree``) or jaxmarl 0.2.0's."""
    import jax

    jax.config.update("jax_enable_x64", True)
    if not hasattr(jax, "tree_map"):
        jax.tree_map = jax.tree_util.tree_map
    import jax.numpy as jnp
    from jaxmarl.environments.mpe.simple_facmac import SimpleFacmacMPE
    from jaxmarl.environments.mpe.simple_spread import SimpleSpreadMPE
    from jaxmarl.wrappers.baselines import CTRolloutManager, LogWrapper

    discrete = side == "fork"
    if discrete:
        tag = SimpleFacmacMPE(num_good_agents=1, num_adversaries=3, num_landmarks=2, view_radius=1.5,
                              score_function="min", action_type="Discrete")
    else:
        tag = SimpleFacmacMPE(num_good_agents=1, num_adversaries=3, num_landmarks=2, view_radius=1.5,
                              score_function="min")
    spread = SimpleSpreadMPE(num_agents=3, num_landmarks=3, local_ratio=0.5)

    def encode(env: Any, moves: np.ndarray, one_hot: bool) -> dict[str, Any]:
        if one_hot:
            return {a: jnp.asarray(np.eye(5)[m]) for a, m in zip(env.agents, moves)}
        return {a: jnp.asarray(int(m)) for a, m in zip(env.agents, moves)}

    def episode(env: Any, manager: Any, reset_key: int, start: list | None, policy: str, seed: int,
                one_hot: bool, prey: bool) -> dict[str, Any]:
        rng = np.random.default_rng(seed)
        _, state = env.reset(jax.random.PRNGKey(reset_key))
        if start is not None:
            state = state.replace(p_pos=jnp.asarray(start, dtype=jnp.float64))
        n = env.num_agents
        obs = env.get_obs(state)
        record: dict[str, Any] = {"start_pos": exact(state.p_pos),
                                  "reset_obs": rounded([obs[a] for a in env.agents], OBS_DIGITS)}
        if start is None:
            # The pipeline's view of the same reset: 20-entry obs (16 + one-hot id) and state.
            pipeline_obs = manager.wrapped_reset(jax.random.PRNGKey(reset_key))[0]
            record["pipeline_reset_obs"] = rounded([pipeline_obs[a] for a in env.agents], OBS_DIGITS)
            record["pipeline_reset_state"] = rounded(pipeline_obs["__all__"], OBS_DIGITS)
        steps, draws = [], []
        step = jax.jit(env.step_env)
        keys = jax.random.split(jax.random.PRNGKey(1000 + seed), env.max_steps + 1)
        for t, key in enumerate(keys):
            pos = np.asarray(state.p_pos)
            if prey:
                moves = np.append(predator_moves(rng, pos, 0.0 if policy == "chaser" else 0.3), rng.integers(0, 5))
                force = np.asarray(env._prey_policy(key, state, N_PREDATORS - 1))
                if t in PREY_DRAW_STEPS:
                    # The uniforms _prey_policy draws: its two splits of the key, in order.
                    rest, length_key = jax.random.split(key)
                    _, turn_key = jax.random.split(rest)
                    draws.append({"step": t, "pos": exact(pos),
                                  "lengths": exact(jax.random.uniform(length_key, (100,), minval=0.0, maxval=1.0)),
                                  "turns": exact(jax.random.uniform(turn_key, (100,), minval=0.0, maxval=2.0)),
                                  "force": exact(force)})
            else:
                moves = rng.integers(0, 5, n)
            obs, state, reward, done, _ = step(key, state, encode(env, moves, one_hot))
            team = manager.global_reward(reward)
            global_state = manager.global_state(obs, state)
            assert np.array_equal(np.asarray(global_state), np.concatenate([np.asarray(obs[a]) for a in env.agents]))
            # Each observation starts with the agent's own velocity and position: no separate copy.
            row = {"actions": [int(m) for m in moves], "obs": rounded([obs[a] for a in env.agents], OBS_DIGITS),
                   "rewards": exact([reward[a] for a in env.agents]),
                   "team_reward": float(team), "done": bool(done["__all__"])}
            if prey:
                row["prey_force"] = exact(force)
            steps.append(row)
        record["steps"] = steps
        if prey:
            record["prey_draws"] = draws
        return record

    if discrete:
        tag_manager = CTRolloutManager(LogWrapper(tag), batch_size=1)
    else:
        # 0.2.0's facmac env has Box actions, which CTRolloutManager cannot wrap (it reads each
        # action space's n); the cross-check sums all agents' rewards and observations as it would.
        class tag_manager:  # noqa: N801 - stands in for an instance
            training_agents, obs_size = tag.agents, 16 + tag.num_agents

            @staticmethod
            def global_reward(reward: dict) -> Any:
                return sum(reward[a] for a in tag.agents)

            @staticmethod
            def global_state(obs: dict, state: Any) -> Any:
                return jnp.concatenate([obs[a] for a in tag.agents])

            @staticmethod
            def wrapped_reset(key: Any) -> Any:
                obs, state = tag.reset(key)
                obs = {a: jnp.concatenate([obs[a], jnp.eye(tag.num_agents)[i]]) for i, a in enumerate(tag.agents)}
                return {**obs, "__all__": jnp.concatenate([o[:16] for o in obs.values()])}, state
    spread_manager = CTRolloutManager(LogWrapper(spread), batch_size=1)
    meta = {"training_agents": list(tag_manager.training_agents), "obs_size": int(tag_manager.obs_size),
            "max_steps": int(tag.max_steps)}
    return {
        "tag_meta": meta,
        "tag": [episode(tag, tag_manager, 0, None, "chaser", 0, not discrete, True),
                episode(tag, tag_manager, 1, BOUNDARY_START, "mixed", 1, not discrete, True)],
        "spread_meta": {"training_agents": list(spread_manager.training_agents), "max_steps": int(spread.max_steps),
                        "local_ratio": float(spread.local_ratio)},
        "spread": [episode(spread, spread_manager, 2, None, "random", 2, False, False),
                   episode(spread, spread_manager, 3, CROWDED_START, "random", 3, False, False)],
    }


# ------------------------------------------------------------------------------------- facmac


GYM_STUB = {
    "gym/__init__.py": "from . import spaces\n\n\nclass Env:\n    pass\n\n\nclass Space:\n    pass\n",
    "gym/spaces/__init__.py": (
        "prng = None\n\n\nclass Box:\n    def __init__(self, low, high, shape, dtype=None):\n"
        "        self.low, self.high, self.shape = low, high, shape\n\n\n"
        "class Discrete:\n    def __init__(self, n):\n        self.n = n\n\n\n"
        "class Tuple:\n    def __init__(self, spaces):\n        self.spaces = spaces\n"),
    "gym/envs/__init__.py": "",
    "gym/envs/registration.py": "class EnvSpec:\n    pass\n",
}


# FACMAC's particle.yaml, the config of its predator-prey runs.
FACMAC_ENV_ARGS = {"benchmark": False, "episode_limit": 25, "scenario_name": "continuous_pred_prey_3a",
                   "state_mode": "all", "agent_view_radius": 1.5, "score_function": "min", "partial_obs": True}


def facmac_tree(facmac_src: str, tree: Path) -> None:
    """FACMAC's particle env under ``tree``, as its packages ``envs`` and ``utils``, beside the stub
    ``gym`` (see the module docstring)."""
    for name, text in GYM_STUB.items():
        (tree / name).parent.mkdir(parents=True, exist_ok=True)
        (tree / name).write_text(text)
    src = Path(facmac_src) / "src"
    (tree / "envs").mkdir()
    (tree / "envs" / "__init__.py").write_text("")  # FACMAC's imports smac and mujoco
    os.symlink(src / "envs" / "multiagentenv.py", tree / "envs" / "multiagentenv.py")
    os.symlink(src / "envs" / "particle", tree / "envs" / "particle")
    os.symlink(src / "utils", tree / "utils")


def facmac_env() -> Any:
    """A fresh FACMAC ``Particle`` env of ``FACMAC_ENV_ARGS`` (its ``envs`` package, laid out by
    ``facmac_tree``, is the side's own: the side runs in a process of its own). It draws from
    numpy's global generator."""
    import contextlib
    import io

    from envs.particle import Particle

    with contextlib.redirect_stdout(io.StringIO()):  # make_world prints every agent's view radius
        return Particle(env_args=FACMAC_ENV_ARGS)


def facmac_side() -> dict[str, Any]:
    def episode(seed: int, start: list | None, policy: str) -> dict[str, Any]:
        np.random.seed(seed)
        rng = np.random.default_rng(seed)
        env = facmac_env()
        env.reset()
        world = env.world
        if start is not None:
            for entity, p in zip(world.entities, start):
                entity.state.p_pos = np.array(p, dtype=np.float64)
                entity.state.p_vel = np.zeros(2)
        prey = world.agents[N_PREDATORS]
        policy_fn = prey.action_callback
        calls: list[dict[str, Any]] = []

        def recording_prey(agent: Any, w: Any) -> np.ndarray:
            state = np.random.get_state()
            lengths, turns = np.random.uniform(0, 1, 100), np.random.uniform(0, 2, 100)
            np.random.set_state(state)  # the policy draws the same two arrays itself
            force = policy_fn(agent, w)
            calls.append({"lengths": lengths, "turns": turns, "force": force.copy(),
                          "pos": np.array([e.state.p_pos for e in w.entities])})
            return force

        prey.action_callback = recording_prey
        record = {"start_pos": exact([e.state.p_pos for e in world.entities]),
                  "reset_obs": rounded(env.get_obs(), OBS_DIGITS)}
        steps, terminated = [], False
        while not terminated:
            pos = np.array([a.state.p_pos for a in world.agents])
            moves = predator_moves(rng, pos, 0.0 if policy == "chaser" else 0.3)
            reward_n, terminated, info = env.step([MOVES[m].copy() for m in moves])
            obs, state = env.get_obs(), env.get_state()
            assert np.array_equal(state, np.concatenate(obs)) and len(state) == 48
            assert calls[-1]["force"].dtype == np.float32
            # FACMAC never observes its scripted prey: its position and velocity are stored apart.
            prey_pos_vel = rounded(np.r_[prey.state.p_pos, prey.state.p_vel], OBS_DIGITS)
            steps.append({"actions": [int(m) for m in moves], "prey_force": exact(calls[-1]["force"]),
                          "obs": rounded(obs, OBS_DIGITS), "prey_pos_vel": prey_pos_vel,
                          "rewards": exact(reward_n), "team_reward": float(reward_n[0]),
                          "done": bool(terminated), "episode_limit": bool(info["episode_limit"])})
        record["steps"] = steps
        record["prey_draws"] = [{"step": t, "pos": exact(calls[t]["pos"]), "lengths": exact(calls[t]["lengths"]),
                                 "turns": exact(calls[t]["turns"]), "force": exact(calls[t]["force"])}
                                for t in PREY_DRAW_STEPS]
        return record

    return {"tag": [episode(0, None, "chaser"), episode(1, BOUNDARY_START, "mixed")]}


# ------------------------------------------------------------------------------------- driver


def run_side(python: str, side: str, lay_out: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """One side's data, from this file run by ``python`` with ``--side``; ``lay_out`` puts the
    source code that side imports into a temporary folder, which heads the side's PYTHONPATH."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{side}.json"
        env = dict(os.environ)
        if lay_out is not None:
            tree = Path(tmp) / "imports"
            lay_out(tree)
            env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [os.environ.get("PYTHONPATH")])])
        subprocess.run([python, __file__, "--side", side, "--out", str(out)], check=True, env=env)
        return json.loads(out.read_text())


def max_gap(a: Any, b: Any, key: str) -> float:
    """Largest |a - b| of field ``key`` over two sides' episodes and steps."""
    return max(float(np.max(np.abs(np.asarray(sa[key], float) - np.asarray(sb[key], float))))
               for ea, eb in zip(a, b) for sa, sb in zip(ea["steps"], eb["steps"]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jax-python", help="python of a venv with jaxmarl==0.2.0 (and so jax, gymnax, ...)")
    parser.add_argument("--fork-src", help="checkout of corentinartaud/jaxmarl at simple_facmac_discrete")
    parser.add_argument("--facmac-src", help="checkout of oxwhirl/facmac")
    parser.add_argument("--facmac-python", default=sys.executable, help="python with numpy for FACMAC's side")
    parser.add_argument("--out-dir", default=str(ROOT / "tests" / "envs" / "mpe" / "data"))
    parser.add_argument("--side", choices=["fork", "jaxmarl", "facmac"], help="internal: run one source")
    parser.add_argument("--out", help="internal: where a side writes its JSON")
    args = parser.parse_args()
    if args.side:
        data = facmac_side() if args.side == "facmac" else jax_side(args.side)
        Path(args.out).write_text(json.dumps(data))
        return 0
    if not (args.jax_python and args.fork_src and args.facmac_src):
        parser.error("--jax-python, --fork-src and --facmac-src are all needed (see the docstring)")
    fork = run_side(args.jax_python, "fork", lambda tree: fork_tree(args.fork_src, tree))
    release = run_side(args.jax_python, "jaxmarl")
    facmac = run_side(args.facmac_python, "facmac", lambda tree: facmac_tree(args.facmac_src, tree))
    gaps = {f"{task} {key}": max_gap(fork[task], release[task], key)
            for task in ("tag", "spread") for key in ("obs", "rewards", "team_reward")}
    for name, gap in gaps.items():
        print(f"fork (JaxMARL 0.0.2 + Discrete) vs jaxmarl 0.2.0, {name}: max |diff| {gap:.3g}")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sources = {
        "mpe_facmac_tag_jaxmarl.json": {
            "source": "corentinartaud/jaxmarl@7e3cb2d (simple_facmac_discrete) SimpleFacmacMPE(1, 3, 2, "
                      "view_radius=1.5, score_function='min', action_type='Discrete') in CTRolloutManager("
                      "LogWrapper(env)), jax_enable_x64; benchmarks/generate_mpe_vectors.py",
            "meta": fork["tag_meta"], "episodes": fork["tag"]},
        "mpe_facmac_tag_facmac.json": {
            "source": "oxwhirl/facmac@d7e62b8 Particle(continuous_pred_prey_3a, particle.yaml); "
                      "benchmarks/generate_mpe_vectors.py",
            "episodes": facmac["tag"]},
        "mpe_spread_jaxmarl.json": {
            "source": "jaxmarl 0.2.0 SimpleSpreadMPE(num_agents=3, num_landmarks=3, local_ratio=0.5) in "
                      "CTRolloutManager(LogWrapper(env)), jax_enable_x64; benchmarks/generate_mpe_vectors.py",
            "meta": release["spread_meta"], "episodes": release["spread"],
            "fork_max_abs_diff": {k.split(" ", 1)[1]: v for k, v in gaps.items() if k.startswith("spread")}},
    }
    for name, data in sources.items():
        path = out / name
        path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
