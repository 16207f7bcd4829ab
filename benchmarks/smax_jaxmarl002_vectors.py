"""Conformance vectors from the real jaxmarl 0.0.2 (the JaxMARL paper's release) for ``jaxmarl_version="0.0.2"``.

Writes ``tests/envs/smax/data/smax_jaxmarl002_vectors.json`` (compact JSON), read by
``tests/envs/smax/test_smax_jaxmarl002.py``. jaxmarl 0.0.2 needs an old jax and must stay out
of the project's venv; the install used (Python 3.11; jaxmarl's own requirements pull brax,
wandb and hydra, which SMAX never uses, so the wheel goes in without its dependencies)::

    python3 -m venv /work/jax002
    /work/jax002/bin/pip install jax==0.4.25 jaxlib==0.4.25 flax==0.8.1
    /work/jax002/bin/pip install numpy==1.26.4 "scipy<1.13" ml-dtypes==0.3.2
    /work/jax002/bin/pip install --no-deps jaxmarl==0.0.2 gymnax==0.0.6
    /work/jax002/bin/pip install gym==0.26.2 six safetensors "matplotlib<3.9"
    nice -n 19 /work/jax002/bin/python benchmarks/smax_jaxmarl002_vectors.py   # from the repo root

(flax 0.8.1 brings chex and optax; numpy, scipy and ml-dtypes are then pinned back to builds
that jaxlib 0.4.25 loads.) ``jaxmarl.environments`` imports its Brax envs, so this script puts a
stand-in ``brax`` module in ``sys.modules`` before the import (only here, never in the project).
Without jaxmarl the script prints these instructions and exits 0.

What is recorded, per map (``--maps``):

* ``episodes``: ``--episodes`` episodes of ``HeuristicEnemySMAX`` (default kwargs), each up to
  ``--steps`` env steps (fewer when it ends). The allies play JaxMARL's own heuristic
  (``create_heuristic_policy(env, 0)``), replaced with probability ``--epsilon`` by a uniform
  action over all 5 + n_enemies actions, available or not; dead allies are never masked, so they
  keep moving as 0.0.2 lets them (the heuristic of a dead unit reads an all-zero observation and
  walks north or east), and so do dead enemies. Every state of the episode (before the first
  step and after each) with all units' observations, the world state and both teams' avail
  masks (the observations of every 4th state, of each state where a unit has just died and of
  the last one: ``obs_steps``); every transition's joint actions (allies, then the enemies'
  heuristic actions), its cooldown draws (those of attackers; the others are never read and are
  written as 0), rewards (ally, enemy) and done flag; the enemies' heuristic states before each
  step and the opposing slot each enemy's chase draw picked.
* ``statistics``: ``--stat-episodes`` episodes per ally policy, vmapped: JaxMARL's heuristic for
  the allies with an unavailable action replaced by stop (so dead allies stop, as the project's
  SMAXEnv requires), and on 3m also uniform random allies over the avail mask. Win rate (terminal
  ally reward >= 1, as SMAXLogWrapper), unscaled return, length.

The episodes are stepped as ``EnemySMAX.step_env`` does (no auto-reset): split the step key
into the world key and the enemies' key, the heuristic on the pre-step enemy observations, then
``SMAX.step_env`` on the joint actions; the first steps of every map are checked against
``HeuristicEnemySMAX.step_env`` itself. Cooldown draws are recomputed from the world key as
``SMAX._world_step`` splits it: substep s uses ``split(split(key)[1], N)`` (carrying the first
half), unit i's draw is ``uniform(keys[i])`` in [0, 1), which the port turns into the same
``base + 3 dt u - dt`` (the generator checks every fired cooldown against it). The chase slot is
``choice(split(enemy_key)[0], K, p=visible / sum)``, as the heuristic draws its movement target.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import types
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "envs" / "smax" / "data" / "smax_jaxmarl002_vectors.json"
INSTALL = """jaxmarl 0.0.2 is not importable. Install it in a separate venv (never the project's), e.g.
    python3 -m venv /work/jax002
    /work/jax002/bin/pip install jax==0.4.25 jaxlib==0.4.25 flax==0.8.1
    /work/jax002/bin/pip install numpy==1.26.4 "scipy<1.13" ml-dtypes==0.3.2
    /work/jax002/bin/pip install --no-deps jaxmarl==0.0.2 gymnax==0.0.6
    /work/jax002/bin/pip install gym==0.26.2 six safetensors "matplotlib<3.9"
and run this script with /work/jax002/bin/python from the repository root."""
DEFAULT_MAPS = ["3m", "2s3z", "5m_vs_6m", "3s5z", "3s_vs_5z", "6h_vs_8z", "smacv2_5_units"]
STOP = 4
N_MOVE_ACTIONS = 5
OBS_EVERY = 4


def install_brax_stand_in() -> None:
    """``jaxmarl.environments`` imports ``from brax import envs`` for its MABrax envs (never used here)."""
    if "brax" in sys.modules:
        return
    brax = types.ModuleType("brax")

    def create(*args: Any, **kwargs: Any) -> None:
        raise ImportError("brax stand-in of benchmarks/smax_jaxmarl002_vectors.py: MABrax is not available")

    brax.envs = types.SimpleNamespace(State=object, create=create)
    sys.modules["brax"] = brax


def f32_list(array: Any) -> Any:
    """Nested lists of the shortest decimals that read back as the same float32 values."""
    array = np.asarray(array, dtype=np.float32)
    flat = [float(str(v)) for v in array.ravel()]
    return np.asarray(flat, dtype=object).reshape(array.shape).tolist() if array.ndim else flat[0]


def int_list(array: Any) -> Any:
    return np.asarray(array).astype(np.int64).tolist()


class Recorder:
    """One map's jaxmarl 0.0.2 env, its jitted pieces and the episode recorder."""

    def __init__(self, map_name: str) -> None:
        import jax
        import jax.numpy as jnp
        from jaxmarl.environments.smax import HeuristicEnemySMAX, map_name_to_scenario
        from jaxmarl.environments.smax.heuristic_enemy import (
            create_heuristic_policy,
            get_heuristic_policy_initial_state,
        )

        self.jax, self.jnp = jax, jnp
        self.map_name = map_name
        self.env = HeuristicEnemySMAX(scenario=map_name_to_scenario(map_name))
        self.smax = self.env._env
        self.na, self.ne = self.smax.num_allies, self.smax.num_enemies
        self.n = self.na + self.ne
        self.substeps = self.smax.world_steps_per_env_step
        self.ally_heuristic = create_heuristic_policy(self.smax, 0, shoot=True, attack_mode="closest")
        initial = get_heuristic_policy_initial_state()
        self.ally_initial = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *([initial] * self.na))
        smax, env = self.smax, self.env
        n, na, ne = self.n, self.na, self.ne
        stride = len(smax.unit_features)
        first_enemy = (ne - 1) * stride  # an enemy's first opposing (ally) slot

        def obs_all(state):
            obs = smax.get_obs(state)
            return jnp.stack([obs[a] for a in smax.agents])

        def avail_all(state):
            avail = smax.get_avail_actions(state)
            return [avail[a] for a in smax.agents]

        def jitter(world_key):
            """[S, N] U[0, 1): each unit's cooldown draw in each substep of SMAX.step_env."""
            rows = []
            key = world_key
            for _ in range(self.substeps):
                key, step_key = jax.random.split(key)
                keys = jax.random.split(step_key, n)
                rows.append(jax.vmap(jax.random.uniform)(keys))
            return jnp.stack(rows)

        def chase_slots(action_key, enemy_obs):
            """[ne] the opposing slot each enemy's movement draw picks (0 where it sees none)."""
            enemy_keys = jax.random.split(action_key, ne)

            def one(key, obs):
                key, _ = jax.random.split(key)
                visible = obs[first_enemy: first_enemy + stride * na: stride] > 0
                p = visible / jnp.sum(visible)
                return jnp.where(visible.any(), jax.random.choice(key, jnp.arange(na), p=p), 0)

            return jax.vmap(one)(enemy_keys, enemy_obs)

        def transition(step_key, state, ally_actions):
            """EnemySMAX.step_env without the auto-reset, keeping what it computes on the way."""
            jaxmarl_state = state.state
            enemy_obs = obs_all(jaxmarl_state)[na:]
            world_key, action_key = jax.random.split(step_key)
            enemy_actions, enemy_ps = env.get_enemy_actions(action_key, state.enemy_policy_state, enemy_obs)
            actions = {**enemy_actions, **{a: ally_actions[i] for i, a in enumerate(env.agents)}}
            _, next_jaxmarl, rewards, dones, _ = smax.step_env(world_key, jaxmarl_state, actions)
            joint = jnp.stack([actions[a] for a in smax.agents])
            next_state = state.replace(state=next_jaxmarl, enemy_policy_state=enemy_ps)
            reward_pair = jnp.stack([rewards["ally_0"], rewards["enemy_0"]])
            return (next_state, joint, reward_pair, dones["__all__"], jitter(world_key),
                    chase_slots(action_key, enemy_obs))

        def ally_actions(key, ally_ps, ally_obs, epsilon):
            k_heuristic, k_coin, k_random = jax.random.split(key, 3)
            acts, ally_ps = jax.vmap(self.ally_heuristic)(jax.random.split(k_heuristic, na), ally_ps, ally_obs)
            coin = jax.random.uniform(k_coin, (na,)) < epsilon
            rand = jax.random.randint(k_random, (na,), 0, N_MOVE_ACTIONS + ne)
            return jnp.where(coin, rand, acts), ally_ps

        self.obs_all = jax.jit(obs_all)
        self.avail_all = jax.jit(avail_all)
        self.world_state = jax.jit(smax.get_world_state)
        self.transition = jax.jit(transition)
        self.ally_actions = jax.jit(ally_actions)
        self.reset = jax.jit(env.reset)
        self.step_env = jax.jit(env.step_env)

    def snapshot(self, state) -> dict[str, Any]:
        s = state.state
        return {
            "unit_positions": np.asarray(s.unit_positions), "unit_health": np.asarray(s.unit_health),
            "unit_alive": np.asarray(s.unit_alive), "unit_weapon_cooldowns": np.asarray(s.unit_weapon_cooldowns),
            "prev_actions": np.asarray(s.prev_actions), "time": int(s.time), "terminal": bool(s.terminal),
            "default_target": np.asarray(state.enemy_policy_state.default_target),
            "last_attacked_enemy": np.asarray(state.enemy_policy_state.last_attacked_enemy),
            "obs": np.asarray(self.obs_all(s)), "world_state": np.asarray(self.world_state(s)),
            "avail": [np.asarray(a) for a in self.avail_all(s)],
        }

    def episode(self, seed: int, steps: int, epsilon: float, check_steps: int) -> dict[str, Any]:
        jax = self.jax
        key = jax.random.PRNGKey(seed)
        key, k_reset = jax.random.split(key)
        obs, state = self.reset(k_reset)
        ally_ps = self.ally_initial
        snaps = [self.snapshot(state)]
        actions, rewards, dones, jitters, chases = [], [], [], [], []
        for t in range(steps):
            key, k_ally, k_step = jax.random.split(key, 3)
            ally_obs = self.jnp.stack([obs[a] for a in self.env.agents])
            acts, ally_ps = self.ally_actions(k_ally, ally_ps, ally_obs, epsilon)
            next_state, joint, reward, done, jitter, chase = self.transition(k_step, state, acts)
            if t < check_steps:  # the replication against HeuristicEnemySMAX.step_env itself
                obs_ref, state_ref, rew_ref, done_ref, _ = self.step_env(k_step, state,
                                                                        {a: acts[i] for i, a in enumerate(self.env.agents)})
                same = jax.tree_util.tree_map(lambda x, y: bool(np.array_equal(np.asarray(x), np.asarray(y))),
                                              state_ref, next_state)
                assert all(jax.tree_util.tree_leaves(same)), f"{self.map_name}: replicated step differs at t={t}"
                assert float(rew_ref["ally_0"]) == float(reward[0]) and bool(done_ref["__all__"]) == bool(done)
            obs = {a: o for a, o in zip(self.smax.agents, self.obs_all(next_state.state))}
            state = next_state
            snaps.append(self.snapshot(state))
            actions.append(np.asarray(joint))
            rewards.append(np.asarray(reward))
            dones.append(bool(done))
            jitters.append(np.asarray(jitter))
            chases.append(np.asarray(chase))
            if done:
                break
        self.check_cooldowns(snaps, actions, jitters, np.asarray(state.state.unit_types))
        # a draw is read only by a unit that fires, so only attackers' draws are kept (others 0)
        jitters = [np.where(np.asarray(a)[None, :] >= N_MOVE_ACTIONS, j, 0.0) for a, j in zip(actions, jitters)]
        # all units' observations (the bulk of the file) of every OBS_EVERY-th state, of each
        # state where a unit has just died, and of the last one
        alive = np.asarray([s["unit_alive"] for s in snaps])
        obs_steps = sorted({0, len(snaps) - 1} | set(range(0, len(snaps), OBS_EVERY))
                           | {t for t in range(1, len(snaps)) if (alive[t] != alive[t - 1]).any()})
        return {
            "seed": seed,
            "epsilon": epsilon,
            "unit_types": int_list(np.asarray(state.state.unit_types)),
            "states": {
                "unit_positions": f32_list([s["unit_positions"] for s in snaps]),
                "unit_health": f32_list([s["unit_health"] for s in snaps]),
                "unit_alive": [s["unit_alive"].tolist() for s in snaps],
                "unit_weapon_cooldowns": f32_list([s["unit_weapon_cooldowns"] for s in snaps]),
                "prev_actions": [int_list(s["prev_actions"]) for s in snaps],
                "time": [s["time"] for s in snaps],
                "terminal": [s["terminal"] for s in snaps],
            },
            "obs_steps": obs_steps,
            "obs": f32_list([snaps[t]["obs"] for t in obs_steps]),
            "world_state": f32_list([s["world_state"] for s in snaps]),
            "avail": [[int_list(a) for a in s["avail"]] for s in snaps],
            "heuristic": {
                "default_target": f32_list([s["default_target"] for s in snaps]),
                "last_attacked_enemy": [int_list(s["last_attacked_enemy"]) for s in snaps],
                "chase_slot": [int_list(c) for c in chases],
            },
            "actions": [int_list(a) for a in actions],
            "jitter": f32_list(jitters),
            "rewards": f32_list(rewards),
            "done": dones,
        }

    def check_cooldowns(self, snaps, actions, jitters, unit_types) -> None:
        """The recomputed cooldown draws explain every cooldown: after a step a unit's cooldown is
        either its old one minus S dt (it never fired) or, for the substep s of its last shot,
        base + (3 dt u_s - dt) - (S - 1 - s) dt."""
        dt = np.float32(self.smax.time_per_step)
        base = np.asarray(self.smax.unit_type_weapon_cooldowns, dtype=np.float32)[unit_types]
        substeps = self.substeps
        for t, (act, jit) in enumerate(zip(actions, jitters)):
            before, after = snaps[t]["unit_weapon_cooldowns"], snaps[t + 1]["unit_weapon_cooldowns"]
            for i in range(self.n):
                if abs(after[i] - (before[i] - substeps * dt)) < 1e-4:
                    continue
                fired = [base[i] + (jit[s, i] * 3 * dt - dt) - (substeps - 1 - s) * dt for s in range(substeps)]
                assert act[i] >= N_MOVE_ACTIONS and min(abs(after[i] - f) for f in fired) < 1e-5, (
                    f"{self.map_name}: step {t}, unit {i}: cooldown {after[i]} is not explained by the draws")


def statistics(map_name: str, episodes: int, seed: int, ally_policy: str) -> dict[str, Any]:
    """Win rate, return and length of ``episodes`` vmapped episodes (no auto-reset, 101 steps)."""
    import jax
    import jax.numpy as jnp
    from jaxmarl.environments.smax import HeuristicEnemySMAX, map_name_to_scenario
    from jaxmarl.environments.smax.heuristic_enemy import (
        create_heuristic_policy,
        get_heuristic_policy_initial_state,
    )

    env = HeuristicEnemySMAX(scenario=map_name_to_scenario(map_name))
    smax = env._env
    na = smax.num_allies
    limit = smax.max_steps + 1
    policy = create_heuristic_policy(smax, 0, shoot=True, attack_mode="closest")
    initial = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *([get_heuristic_policy_initial_state()] * na))

    def one(key):
        key, k_reset = jax.random.split(key)
        obs, state = env.reset(k_reset)

        def body(carry, k):
            state, obs, ps, done, ret, length, won = carry
            k_ally, k_step = jax.random.split(k)
            avail_d = env.get_avail_actions(state)
            avail = jnp.stack([avail_d[a] for a in env.agents])
            if ally_policy == "heuristic":
                ally_obs = jnp.stack([obs[a] for a in env.agents])
                acts, ps = jax.vmap(policy)(jax.random.split(k_ally, na), ps, ally_obs)
                acts = jnp.where(avail[jnp.arange(na), acts] == 1, acts, STOP)
            else:
                acts = jax.random.categorical(k_ally, jnp.log(avail.astype(jnp.float32)), axis=-1)
            obs, state, rewards, dones, _ = env.step_env(k_step, state, {a: acts[i] for i, a in enumerate(env.agents)})
            reward = rewards["ally_0"]
            active = ~done
            ret = ret + jnp.where(active, reward, 0.0)
            length = length + active
            won = jnp.where(active & dones["__all__"], reward >= 1.0, won)
            return (state, obs, ps, done | dones["__all__"], ret, length, won), None

        carry = (state, obs, initial, jnp.array(False), jnp.array(0.0), jnp.array(0), jnp.array(False))
        (_, _, _, done, ret, length, won), _ = jax.lax.scan(body, carry, jax.random.split(key, limit))
        return done, ret, length, won

    run = jax.jit(jax.vmap(one))
    done, ret, length, won = (np.asarray(x) for x in run(jax.random.split(jax.random.PRNGKey(seed), episodes)))
    assert done.all(), f"{map_name}: an episode outlived {limit} steps"
    return {
        "ally_policy": ally_policy, "episodes": episodes, "seed": seed,
        "win_rate": float(won.mean()), "return_mean": float(ret.mean()), "return_sd": float(ret.std()),
        "length_mean": float(length.mean()), "length_sd": float(length.std()),
        "length_min": int(length.min()), "length_max": int(length.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=DEFAULT_MAPS)
    parser.add_argument("--episodes", type=int, default=2, help="recorded episodes per map")
    parser.add_argument("--steps", type=int, default=40, help="most recorded steps per episode")
    parser.add_argument("--epsilon", type=float, default=0.2, help="probability of a uniform ally action")
    parser.add_argument("--check-steps", type=int, default=3,
                        help="steps per episode checked against HeuristicEnemySMAX.step_env itself")
    parser.add_argument("--stat-episodes", type=int, default=4096)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    install_brax_stand_in()
    try:
        import jax
        import jaxmarl  # noqa: F401  (its availability is what is tested here)
    except ImportError:
        print(INSTALL)
        sys.exit(0)
    from importlib.metadata import version

    if version("jaxmarl") != "0.0.2":
        print(f"this script records jaxmarl 0.0.2, found jaxmarl {version('jaxmarl')}\n{INSTALL}")
        sys.exit(2)
    data: dict[str, Any] = {
        "readme": (
            "Generated by benchmarks/smax_jaxmarl002_vectors.py with jaxmarl 0.0.2 "
            f"(jax {jax.__version__}, {jax.default_backend()}): HeuristicEnemySMAX, default kwargs, "
            "no auto-reset. Per map: episodes (states before the first step and after each, with all "
            "units' obs (allies then enemies; of the states listed in obs_steps), world_state, avail "
            "(allies then enemies); transitions: joint actions, cooldown draws jitter [S][N] in [0, 1) "
            "(0 for units that do not attack), rewards (ally, enemy), done; the "
            "enemies' heuristic state before each step and the chase slot of each step's draw) and "
            "statistics (win rate, unscaled return, length)."),
        "jaxmarl": version("jaxmarl"), "jax": jax.__version__,
        "maps": {},
    }
    for m, map_name in enumerate(args.maps):
        started = time.perf_counter()
        recorder = Recorder(map_name)
        episodes = [recorder.episode(1000 * m + e, args.steps, args.epsilon, args.check_steps)
                    for e in range(args.episodes)]
        stats = [statistics(map_name, args.stat_episodes, 7 + m, "heuristic")]
        if map_name == "3m":
            stats.append(statistics(map_name, args.stat_episodes, 100 + m, "random"))
        data["maps"][map_name] = {"num_allies": recorder.na, "num_enemies": recorder.ne, "episodes": episodes,
                                  "statistics": stats}
        lengths = [len(e["actions"]) for e in episodes]
        print(f"{map_name}: episodes of {lengths} steps, statistics {[(s['ally_policy'], round(s['win_rate'], 3), round(s['length_mean'], 2)) for s in stats]} "
              f"({time.perf_counter() - started:.0f} s)", flush=True)
    args.out.write_text(json.dumps(data, separators=(",", ":")))
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
