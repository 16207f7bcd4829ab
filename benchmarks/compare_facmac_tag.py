"""The paper's Tag side by side: JaxMARL's SimpleFacmacMPE3a and FACMAC's own predator-prey against
this project's mpe_facmac_tag.

JaxMARL needs jax, which the project never imports; install it in its own venv. FACMAC's env is
plain numpy, run from a checkout of oxwhirl/facmac (``--facmac-src``; see
``generate_mpe_vectors.facmac_env`` for how its module is imported without gym):

    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install "jaxmarl==0.2.0" "jax[cpu]"
    git clone https://github.com/oxwhirl/facmac /tmp/facmac_src
    .venv/bin/python benchmarks/compare_facmac_tag.py --jax-python /tmp/jaxvenv/bin/python \
        --facmac-src /tmp/facmac_src

This process runs our env (both variants, default env_args: the team return is the 3 predators'
sum); the JaxMARL side runs this same file under the jax interpreter (``--side jaxmarl``) and
FACMAC's under this one (``--side facmac``: its ``envs`` package must not meet ours), each
handing back its raw per-step arrays as an .npz, so all sides are summarised by the same numpy
code (FACMAC's team return is ``np.sum(reward_n)``, the same sum). Each side plays
``--episodes`` 25-step episodes per predator policy:

* random: each predator draws one of the 5 discrete moves uniformly;
* chaser: each predator takes the move along the larger axis of its true offset to the prey.

JaxMARL's facmac env takes continuous actions ``[_, -x, +x, -y, +y]``; the one-hot of a discrete
move gives exactly the discrete move's force, so both sides play the same action set. FACMAC's
takes a continuous force direction in [-1, 1]^2: move k is its unit direction. JaxMARL's own
episodes last 26 steps (``done`` is raised when the pre-step counter reaches 25; the paper's
runs reset every 25 steps, see docs/envs.md); here all sides are stepped 25 times from a reset.
Per statistic the table gives mean +- standard error over episodes and z = difference /
combined standard error, for ours against each source.
"""
from __future__ import annotations

import argparse
import json
import runpy
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

# Our env is imported inside the functions that use it: the jax venv that runs JaxMARL's side
# has no mpe2.
runpy.run_path(str(Path(__file__).resolve().parents[1] / "src" / "bootstrap.py"))  # src/ importable: src/bootstrap.py
STEPS = 25
POLICIES = ("random", "chaser")
# Predator obs columns: landmarks 4:8, other predators 8:12, prey 12:14, prey velocity 14:16.
LANDMARKS, PREDATORS, PREY = slice(4, 8), slice(8, 12), slice(12, 14)
N_FACMAC_PREDATORS = 3


def chaser_moves(offsets: Any, xp: Any = np) -> Any:
    """offsets [..., 2] prey minus predator -> the discrete move along the larger axis [...].

    ``xp`` is the array module: numpy here, jax.numpy inside JaxMARL's jitted rollout.
    """
    along_x = xp.abs(offsets[..., 0]) >= xp.abs(offsets[..., 1])
    return xp.where(along_x, xp.where(offsets[..., 0] > 0, 2, 1), xp.where(offsets[..., 1] > 0, 4, 3))


def summarise(reward: np.ndarray, prey_vel: np.ndarray, obs: np.ndarray) -> dict[str, list[float]]:
    """Per-episode statistics -> {name: [mean, standard error]}.

    reward [E, T] team reward; prey_vel [E, T, 2] after each step; obs [E, T + 1, 3, 16] the
    predators' observations from the reset on. A slot is hidden when all its entries are 0.
    """
    hidden = {name: np.all(obs[..., cols] == 0.0, axis=-1) for name, cols in
              (("landmarks", LANDMARKS), ("predators", PREDATORS), ("prey", PREY))}
    per_episode = {
        "capture rate": (reward > 0).any(axis=1),
        "team return": reward.sum(axis=1),
        "contact steps": (reward > 0).sum(axis=1),
        "prey speed": np.linalg.norm(prey_vel, axis=-1).mean(axis=1),
        # Not == 0: in float64 the contact force of an entity up to ~0.75 away is a denormal, not 0.
        "prey at rest (speed < 1e-9)": (np.linalg.norm(prey_vel, axis=-1) < 1e-9).mean(axis=1),
        "landmarks hidden at reset": hidden["landmarks"][:, 0].mean(axis=1),
        "prey hidden at reset": hidden["prey"][:, 0].mean(axis=1),
        "landmarks hidden": hidden["landmarks"].mean(axis=(1, 2)),
        "predators hidden": hidden["predators"].mean(axis=(1, 2)),
        "prey hidden": hidden["prey"].mean(axis=(1, 2)),
        # JaxMARL hides a group wholesale: the other predators and the prey together or not at all.
        "prey and predators hidden apart": (hidden["predators"] != hidden["prey"]).mean(axis=(1, 2)),
    }
    return {
        name: [float(np.mean(x)), float(np.std(x, ddof=1) / np.sqrt(len(x)))]
        for name, x in per_episode.items()
    }


def run_ours(variant: str, policy: str, episodes: int, seed: int, batch_size: int = 100) -> dict[str, np.ndarray]:
    """Raw arrays of ``episodes`` episodes of our env (see ``summarise`` for the shapes)."""
    from envs.mpe.facmac_tag import N_PREDATORS, MPEFacmacTagEnv

    env = MPEFacmacTagEnv(batch_size=batch_size, variant=variant)
    rng = np.random.default_rng(seed)
    rewards, prey_vels, observations = [], [], []
    for start in range(0, episodes, batch_size):
        env.reset(seed=seed + start)
        worlds = [e.unwrapped.world for e in env.envs]
        obs, reward, prey_vel = [env.get_obs()], [], []
        for _ in range(STEPS):
            if policy == "random":
                actions = rng.integers(0, 5, size=(batch_size, N_PREDATORS))
            else:
                pos = np.array([[a.state.p_pos for a in w.agents] for w in worlds])
                actions = chaser_moves(pos[:, N_PREDATORS:] - pos[:, :N_PREDATORS])
            reward.append(env.step(actions)[0])
            obs.append(env.get_obs())
            prey_vel.append([w.agents[N_PREDATORS].state.p_vel for w in worlds])
        rewards.append(np.stack(reward, 1))
        prey_vels.append(np.stack(prey_vel, 1))
        observations.append(np.stack(obs, 1))
    return {
        "reward": np.concatenate(rewards)[:episodes],
        "prey_vel": np.concatenate(prey_vels)[:episodes],
        "obs": np.concatenate(observations)[:episodes],
    }


def run_jaxmarl(policy: str, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """JaxMARL's SimpleFacmacMPE3a (this runs in the jax venv): reward [E, T], obs [E, T + 1, 3, 16]
    and every entity's position and velocity, pos / vel [E, T + 1, 6, 2]."""
    import jax
    import jax.numpy as jnp
    from jaxmarl.environments.mpe.simple_facmac import SimpleFacmacMPE3a

    env = SimpleFacmacMPE3a()
    predators = env.adversaries
    P = len(predators)

    def episode(key):
        key, reset_key = jax.random.split(key)
        obs, state = env.reset(reset_key)

        def step(state, key):
            act_key, step_key = jax.random.split(key)
            if policy == "random":
                moves = jax.random.randint(act_key, (P,), 0, 5)
            else:
                moves = chaser_moves(state.p_pos[P] - state.p_pos[:P], jnp)
            onehot = jax.nn.one_hot(moves, 5)
            actions = {a: onehot[i] for i, a in enumerate(predators)}
            actions.update({a: jnp.zeros(5) for a in env.good_agents})
            obs, state, reward, _, _ = env.step_env(step_key, state, actions)
            team = sum(reward[a] for a in predators)
            return state, (team, jnp.stack([obs[a] for a in predators]), state.p_pos, state.p_vel)

        _, (reward, obs_t, pos_t, vel_t) = jax.lax.scan(step, state, jax.random.split(key, STEPS))
        first = jnp.stack([obs[a] for a in predators])[None]
        return (reward, jnp.concatenate([first, obs_t]), jnp.concatenate([state.p_pos[None], pos_t]),
                jnp.concatenate([state.p_vel[None], vel_t]))

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    reward, obs, pos, vel = map(np.asarray, jax.jit(jax.vmap(episode))(keys))
    return {"reward": reward, "obs": obs, "pos": pos, "vel": vel}


def run_facmac(policy: str, episodes: int, seed: int, facmac_src: str) -> dict[str, np.ndarray]:
    """oxwhirl/facmac's ``Particle`` env (this runs in a process of its own, ``--side facmac``):
    reward [E, T] (the predators' sum), prey_vel [E, T, 2], obs [E, T + 1, 3, 16]."""
    from generate_mpe_vectors import MOVES, facmac_env

    np.random.seed(seed)  # FACMAC's reset and prey draw from numpy's global generator
    rng = np.random.default_rng(seed)
    env = facmac_env(facmac_src)
    world = env.world
    rewards, prey_vels, observations = [], [], []
    for _ in range(episodes):
        env.reset()
        obs, reward, prey_vel = [np.array(env.get_obs())], [], []
        for _ in range(STEPS):
            if policy == "random":
                moves = rng.integers(0, 5, size=N_FACMAC_PREDATORS)
            else:
                pos = np.array([a.state.p_pos for a in world.agents])
                moves = chaser_moves(pos[N_FACMAC_PREDATORS:] - pos[:N_FACMAC_PREDATORS])
            # FACMAC's actions are continuous forces / accel: move k is its unit direction.
            reward_n, _, _ = env.step([MOVES[m].copy() for m in moves])
            reward.append(np.sum(reward_n))
            obs.append(np.array(env.get_obs()))
            prey_vel.append(world.agents[N_FACMAC_PREDATORS].state.p_vel.copy())
        rewards.append(reward)
        prey_vels.append(prey_vel)
        observations.append(obs)
    return {"reward": np.array(rewards), "prey_vel": np.array(prey_vels), "obs": np.array(observations)}


def jaxmarl_prey_draws(pos: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """JaxMARL's prey policy on states pos [S, 6, 2], one fresh key each (jax venv): the
    uniforms it draws, lengths [S, 100] and turns [S, 100], and the force it returns [S, 2]."""
    import jax
    from jaxmarl.environments.mpe.simple_facmac import SimpleFacmacMPE3a

    env = SimpleFacmacMPE3a()
    _, template = env.reset(jax.random.PRNGKey(0))

    def draw(key, p_pos):
        state = template.replace(p_pos=p_pos)
        # The same splits as _prey_policy, to read the uniforms it uses.
        rest, length_key = jax.random.split(key)
        _, turn_key = jax.random.split(rest)
        lengths = jax.random.uniform(length_key, (100,), minval=0.0, maxval=1.0)
        turns = jax.random.uniform(turn_key, (100,), minval=0.0, maxval=2.0)
        # step_env passes index len(u) - 1 = 2 of the predators-only force array.
        return lengths, turns, env._prey_policy(key, state, len(env.adversaries) - 1)

    keys = jax.random.split(jax.random.PRNGKey(seed + 1), len(pos))
    lengths, turns, force = map(np.asarray, jax.jit(jax.vmap(draw))(keys, pos))
    return {"lengths": lengths, "turns": turns, "force": force}


class _Replayed:
    """Stands in for a numpy Generator: ``uniform`` returns recorded draws, in order."""

    def __init__(self, *draws: np.ndarray) -> None:
        self._draws = list(draws)

    def uniform(self, low: float, high: float, size: int) -> np.ndarray:
        draw = self._draws.pop(0)
        assert draw.shape == (size,) and low <= draw.min() and draw.max() <= high
        return draw.astype(np.float64)


def prey_forces(pos: np.ndarray, lengths: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """Our jaxmarl-variant prey force on the same states and uniforms as JaxMARL's -> [S, 2]."""
    from envs.mpe.facmac_prey import prey_force
    from envs.mpe.facmac_tag import N_PREDATORS, FacmacTagScenario

    world = FacmacTagScenario("jaxmarl", 1.5).make_world()
    prey, predators = world.agents[N_PREDATORS], world.agents[:N_PREDATORS]
    sizes = np.array([p.size for p in predators])
    return np.array([
        prey_force(p[N_PREDATORS], prey.size, p[:N_PREDATORS], sizes, _Replayed(u, a), "jaxmarl")
        for p, u, a in zip(pos.astype(np.float64), lengths, turns)
    ])


def replay(pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Our jaxmarl-variant observations and team rewards of JaxMARL's own states.

    pos, vel [E, T + 1, 6, 2] -> (obs [E, T + 1, 3, 16], reward [E, T]), the reward of the
    states after each step. Checks layout, masks and reward exactly, free of any randomness.
    """
    from envs.mpe.facmac_tag import N_PREDATORS, FacmacTagScenario

    scenario = FacmacTagScenario("jaxmarl", 1.5)
    world = scenario.make_world()
    E, T1 = pos.shape[:2]
    obs, reward = np.zeros((E, T1, N_PREDATORS, 16)), np.zeros((E, T1))
    for e in range(E):
        for t in range(T1):
            for entity, p, v in zip(world.entities, pos[e, t].astype(np.float64), vel[e, t].astype(np.float64)):
                entity.state.p_pos, entity.state.p_vel = p, v
            predators = world.agents[:N_PREDATORS]
            obs[e, t] = [scenario.observation(a, world) for a in predators]
            reward[e, t] = sum(scenario.reward(a, world) for a in predators)
    return obs, reward[:, 1:]


def table(columns: dict[str, dict[str, list[float]]], pairs: list[tuple[str, str]]) -> str:
    """Markdown: one row per statistic, one column per side, then per (reference, compared) pair
    the z of ``compared`` vs ``reference``."""
    names = list(next(iter(columns.values())))
    lines = ["| statistic | " + " | ".join(columns) + "".join(f" | z ({c} vs {r})" for r, c in pairs) + " |",
             "|---" * (len(columns) + len(pairs) + 1) + "|"]
    for name in names:
        cells = [f"{columns[c][name][0]:.4g} ± {columns[c][name][1]:.2g}" for c in columns]
        zs = []
        for reference, compared in pairs:
            (m1, s1), (m2, s2) = columns[reference][name], columns[compared][name]
            se = float(np.hypot(s1, s2))
            zs.append("same" if m1 == m2 else (f"{(m2 - m1) / se:+.1f}" if se > 0 else "differs"))
        lines.append(f"| {name} | " + " | ".join(cells + zs) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2000, help="episodes per side and policy")
    parser.add_argument("--seed", type=int, default=0, help="base seed of both sides")
    parser.add_argument("--jax-python", help="python of a venv with jaxmarl==0.2.0 (omit: our side only)")
    parser.add_argument("--replay-episodes", type=int, default=200,
                        help="JaxMARL episodes whose states are replayed through our observation and reward")
    parser.add_argument("--facmac-src", help="checkout of oxwhirl/facmac (omit: no FACMAC column)")
    parser.add_argument("--side", choices=["jaxmarl", "facmac"], help="internal: run one source's side, write --out")
    parser.add_argument("--out", help="internal: .npz file a side writes")
    args = parser.parse_args()
    if args.side == "facmac":
        arrays = {f"{p}/{k}": v for p in POLICIES
                  for k, v in run_facmac(p, args.episodes, args.seed, args.facmac_src).items()}
        np.savez(args.out, **arrays)
        return 0
    if args.side == "jaxmarl":
        arrays = {f"{p}/{k}": v for p in POLICIES for k, v in run_jaxmarl(p, args.episodes, args.seed).items()}
        # The chaser's states, where predators are near the prey, exercise every branch of the prey.
        states = arrays["chaser/pos"][: args.replay_episodes, :STEPS].reshape(-1, 6, 2)
        arrays.update({f"prey/{k}": v for k, v in jaxmarl_prey_draws(states, args.seed).items()}, **{"prey/pos": states})
        np.savez(args.out, **arrays)
        return 0

    jax_arrays = None
    if args.jax_python:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "jaxmarl.npz"
            subprocess.run([args.jax_python, __file__, "--side", "jaxmarl", "--out", str(out), "--episodes",
                            str(args.episodes), "--seed", str(args.seed), "--replay-episodes", str(args.replay_episodes)],
                           check=True)
            with np.load(out) as data:
                jax_arrays = {k: data[k] for k in data.files}
        ours = prey_forces(jax_arrays["prey/pos"], jax_arrays["prey/lengths"], jax_arrays["prey/turns"])
        gap = np.abs(ours - jax_arrays["prey/force"]).max(axis=1)
        print(f"prey force on JaxMARL's chaser states and uniforms ({len(gap)} states): identical to 1e-5 in"
              f" {np.mean(gap < 1e-5):.2%}, max |diff| {gap.max():.2g}, moving in {np.mean(np.any(ours != 0, axis=1)):.1%}")
    facmac_arrays = None
    if args.facmac_src:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "facmac.npz"
            subprocess.run([sys.executable, __file__, "--side", "facmac", "--out", str(out), "--episodes",
                            str(args.episodes), "--seed", str(args.seed), "--facmac-src", args.facmac_src], check=True)
            with np.load(out) as data:
                facmac_arrays = {k: data[k] for k in data.files}
    report = {}
    for policy in POLICIES:
        columns = {}
        if jax_arrays is not None:
            theirs = {k: jax_arrays[f"{policy}/{k}"] for k in ("reward", "obs", "pos", "vel")}
            columns["JaxMARL 0.2.0"] = summarise(theirs["reward"], theirs["vel"][:, 1:, 3], theirs["obs"])
            n = min(args.replay_episodes, args.episodes)
            obs, reward = replay(theirs["pos"][:n], theirs["vel"][:n])
            print(f"\n{policy}: our observations and rewards of JaxMARL's states ({n} episodes x {STEPS + 1} states):"
                  f" max |obs diff| {np.abs(obs - theirs['obs'][:n]).max():.2g},"
                  f" max |reward diff| {np.abs(reward - theirs['reward'][:n]).max():.2g}")
        if facmac_arrays is not None:
            columns["FACMAC"] = summarise(**{k: facmac_arrays[f"{policy}/{k}"] for k in ("reward", "prey_vel", "obs")})
        for variant in ("jaxmarl", "facmac"):
            columns[f"ours, {variant}"] = summarise(**run_ours(variant, policy, args.episodes, args.seed))
        report[policy] = columns
        pairs = [("JaxMARL 0.2.0" if jax_arrays is not None else "ours, facmac", "ours, jaxmarl")]
        if facmac_arrays is not None:
            pairs.append(("FACMAC", "ours, facmac"))
        print(f"\n### {policy} predators, {args.episodes} episodes per column\n")
        print(table(columns, pairs))
    print("\n" + json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
