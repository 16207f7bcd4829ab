"""Runs refused before they start because they could not do their job (preflight.check_can_train,
utils.config.check_evaluate_source): no gradient update possible within t_max, a first rollout
longer than t_max, evaluate without networks. Each exits 2 and writes nothing."""
import json

import pytest

from envs import REGISTRY as env_registry
from main import main
from preflight import check_can_train
from tests_support import CountingEnv

COUNTING = ["--config=qmix", "--env-config=counting", "with", "use_tensorboard=False", "test_nepisode=2",
            "rnn_hidden_dim=8", "mixing_embed_dim=8", "hypernet_embed=8", "save_model=False"]


@pytest.mark.parametrize("unit", ["episode", "chunk"])
def test_a_run_that_can_never_make_an_update_is_refused_before_anything_is_written(tmp_path, capsys,
                                                                                   counting_env_cli, unit):
    results = tmp_path / "results"
    assert main([*COUNTING, f"buffer_unit={unit}", "chunk_length=5", "batch_size=100000", "buffer_size=100000",
                 "t_max=1000", f"local_results_path={results}"]) == 2
    err = capsys.readouterr().err
    most = {"episode": "1000 episodes", "chunk": "406 chunks"}[unit]  # 8 envs: 125 rollouts of 1-step episodes
    assert (f"config key 'batch_size' = 100000: the replay buffer (buffer_size 100000 " in err
            and f"holds at most {most} within t_max 1000 (batch_size_run 8 episodes per rollout): no gradient "
                "update could ever be made" in err)
    assert main([*COUNTING, "train_every=5000", "t_max=1000", f"local_results_path={results}"]) == 2
    assert ("config key 'train_every' = 5000 exceeds the 1039 env steps a run collects at most (t_max 1000 - 1 + "
            "batch_size_run 8 x episode_limit 5)") in capsys.readouterr().err
    assert not results.exists()


@pytest.mark.parametrize("unit,most", [("episode", 10), ("chunk", 6)])
def test_the_best_case_is_reached_so_a_run_that_can_train_is_never_refused(tmp_path, capsys, monkeypatch,
                                                                           counting_env_cli, unit, most):
    """Episodes of one step with episode_limit 1 are the best case, and 2 envs reach t_max 9 after
    4 rollouts at t_env 8 = t_max - 1: after the 5th the buffer holds exactly the bound (10 episodes,
    or chunks of 3 slots: (5 x 2 slots - 1) // 3 = 3 per env). batch_size at the bound trains, one more is refused."""
    monkeypatch.setitem(env_registry, "counting", lambda batch_size, **kw: CountingEnv(
        batch_size, [1] * batch_size, [True] * batch_size, limit=1))
    run = [*COUNTING, f"buffer_unit={unit}", "chunk_length=3", "batch_size_run=2", "t_max=9", "train_every=1",
           f"buffer_size={most + 1}", "learner_log_interval=0", "test_interval=100"]
    assert main([*run, f"batch_size={most + 1}", f"local_results_path={tmp_path / 'refused'}"]) == 2
    assert f"holds at most {most} {unit}s within t_max 9" in capsys.readouterr().err
    assert main([*run, f"batch_size={most}", f"local_results_path={tmp_path / 'trains'}"]) == 0
    (run_dir,) = (p for p in (tmp_path / "trains" / "sacred").glob("*/*/*") if p.name.isdigit())
    assert json.loads((run_dir / "metrics.json").read_text())["loss"]["values"]  # updates, at the last iteration


@pytest.mark.parametrize("override,message", [
    (["evaluate=True"], "config key 'evaluate' = True needs 'checkpoint_path' (the networks to evaluate); "
                        "without one it would evaluate untrained networks"),
    (["batch_size_run=4096", "t_max=1000"], "config key 'batch_size_run' = 4096 exceeds t_max 1000: its first rollout "
                                            "alone would run to t_env >= 4096")])
def test_evaluate_without_networks_or_a_rollout_past_t_max_exit_2_writing_nothing(tmp_path, capsys, counting_env_cli,
                                                                                  override, message):
    results = tmp_path / "results"
    assert main([*COUNTING, *override, f"local_results_path={results}"]) == 2
    assert message in capsys.readouterr().err
    assert not results.exists()


def test_a_rollout_that_may_run_far_past_t_max_is_a_warning(capsys):
    config = {"t_max": 500, "batch_size_run": 8, "train_every": 1, "batch_size": 1, "buffer_size": 10,
              "buffer_unit": "episode", "chunk_length": 1}
    check_can_train(config, episode_limit=62)
    assert "one rollout" not in capsys.readouterr().err
    check_can_train(config, episode_limit=63)
    assert ("one rollout (batch_size_run 8 x episode_limit 63 = 504 env steps at most) is longer than t_max 500: "
            "the run may end as late as t_env 1003") in capsys.readouterr().err
    check_can_train({**config, "batch_size_run": 500}, episode_limit=1)  # a first rollout of t_max steps is fine
