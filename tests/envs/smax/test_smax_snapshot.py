"""SMAX's unit snapshot: obs and state rebuilt from it are bit for bit those the env returned."""
import pickle

import numpy as np
import pytest

from envs.smax import SCENARIOS
from envs.smax.smax_env import SMAXEnv
from envs.smax.snapshot import TAKEN


def random_episodes(env: SMAXEnv, seed: int) -> tuple[dict, np.ndarray, np.ndarray]:
    """Every situation of one batch of random-policy episodes (ended envs keep their final one):
    ``(snapshot {field: [M, ...]}, obs [M, n_agents, obs_dim], state [M, state_dim])``."""
    rng = np.random.default_rng(seed)
    env.reset(seed)
    snapshots, obs, states = [], [], []
    done = np.zeros(env.batch_size, dtype=bool)
    while True:
        snapshots.append({k: np.array(v) for k, v in env.get_unit_snapshot().items()})
        obs.append(env.get_obs())
        states.append(env.get_state())
        if done.all():
            return ({k: np.concatenate([s[k] for s in snapshots]) for k in snapshots[0]}, np.concatenate(obs),
                    np.concatenate(states))
        actions = (rng.random((env.batch_size, env.n_agents, env.n_actions)) * env.get_avail_actions()).argmax(-1)
        done = env.step(actions)[1]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype == np.float32 and np.array_equal(a.view(np.uint32), b.view(np.uint32))


V002 = {"jaxmarl_version": "0.0.2"}


@pytest.mark.parametrize("map_name,env_args", [(name, {}) for name in SCENARIOS] + [
    ("3s5z", {"see_enemy_actions": False}), ("27m_vs_30m", {"map_width": 20.0, "map_height": 20.0}),
    ("3m", V002), ("2s3z", V002), ("6h_vs_8z", V002), ("smacv2_10_units", V002),
    ("3s5z", {**V002, "see_enemy_actions": False})])
def test_rebuilt_obs_and_state_are_the_envs(map_name, env_args):
    env = SMAXEnv(batch_size=8, map_name=map_name, **env_args)
    rebuilder = env.get_env_info()["unit_snapshot"]
    snapshot, obs, state = random_episodes(env, seed=2)
    assert {k: (v.shape[1:], v.dtype) for k, v in snapshot.items()} == rebuilder.fields
    rebuilt = pickle.loads(pickle.dumps(rebuilder)).rebuild(snapshot)
    assert rebuilder.rebuilds == {"obs": obs.shape[1:], "state": state.shape[1:]}
    assert same_bits(rebuilt["obs"], obs) and same_bits(rebuilt["state"], state)


def test_a_slot_without_a_snapshot_rebuilds_to_zeros():
    env = SMAXEnv(batch_size=2, map_name="2s3z")
    rebuilder = env.get_env_info()["unit_snapshot"]
    zeros = {k: np.zeros((3,) + shape, dtype) for k, (shape, dtype) in rebuilder.fields.items()}
    rebuilt = rebuilder.rebuild(zeros)
    assert not rebuilt["obs"].any() and not rebuilt["state"].any()
    # the same all-dead snapshot marked as taken is a situation: its state holds teams and types
    zeros[TAKEN][:] = 1
    assert rebuilder.rebuild(zeros)["state"].any()


def test_the_snapshot_stores_what_each_version_observes():
    # 0.2.0 observes the decoded last move and attack, 0.0.2 the raw last action
    fields = {v: set(SMAXEnv(batch_size=1, jaxmarl_version=v).get_env_info()["unit_snapshot"].fields)
              for v in ("0.2.0", "0.0.2")}
    assert fields["0.2.0"] - fields["0.0.2"] == {"prev_movement_actions", "prev_attack_actions"}
    assert fields["0.0.2"] - fields["0.2.0"] == {"prev_actions"}


@pytest.mark.slow
def test_a_jaxmarl_002_units_run_resumes_bit_for_bit(tmp_path):
    """A QMIX run on 0.0.2's 3m that stores unit snapshots, checkpointed and resumed: every metric
    after the checkpoint equals the straight run's (as tests/components/test_unit_snapshot_replay.py
    checks for 0.2.0)."""
    from main import main
    from test_lifecycle import assert_resume_is_bit_for_bit

    args = ["--config=qmix", "--env-config=smax_3m", "with", "env_args.jaxmarl_version=0.0.2",
            "buffer_obs_dtype=units", "test_interval=200", "test_nepisode=4", "batch_size_run=4", "train_every=50",
            "batch_size=4", "buffer_size=40", "log_interval=200", "runner_log_interval=100",
            "learner_log_interval=1", "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16",
            "chunk_length=16", "use_tensorboard=False", "keep_checkpoints=0", "seed=7", "save_model_interval=300"]
    assert_resume_is_bit_for_bit(main, args, tmp_path)
