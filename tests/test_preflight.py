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


def test_networks_too_large_for_memory_are_refused_naming_rnn_hidden_dim(tmp_path, capsys, counting_env_cli):
    results = tmp_path / "results"
    assert main([*COUNTING, "rnn_hidden_dim=1000000", f"local_results_path={results}"]) == 2
    err = capsys.readouterr().err
    assert "config key 'rnn_hidden_dim' = 1000000" in err and "the networks need at least" in err
    assert "GiB (4 float32 copies of their parameters) but only" in err and "GiB are available" in err
    assert not results.exists()


@pytest.mark.parametrize("agent", ["rnn", "option_rnn", "ldsa"])
@pytest.mark.parametrize("mixer", ["qmix", "vdn"])
def test_the_network_estimate_is_a_lower_bound_of_the_real_parameter_count(agent, mixer):
    from types import SimpleNamespace

    from modules.agents import REGISTRY as agents
    from modules.mixers import REGISTRY as mixers
    from preflight import least_parameter_count

    env_info = {"obs_shape": 7, "n_actions": 5, "state_shape": 11, "n_agents": 3}
    config = {"rnn_hidden_dim": 16, "mixer": mixer, "mixing_embed_dim": 8, "hypernet_embed": 12}
    extra = {"ldsa": {"n_subtasks": 2, "subtask_dim": 4}}.get(agent, {})
    net = agents[agent](env_info["obs_shape"], env_info["n_actions"], config["rnn_hidden_dim"], **extra)
    args = SimpleNamespace(**config, mixer_init_scale=1.0)
    mix = mixers[mixer](env_info["n_agents"], env_info["state_shape"], args)
    real = sum(p.numel() for m in (net, mix) for p in m.parameters())
    estimate = least_parameter_count(config, env_info)
    assert estimate <= real
    if agent == "rnn" and mixer == "qmix":
        assert estimate == real  # exact where the input is just the observation


def test_use_cuda_without_a_cuda_device_is_refused_before_anything_is_written(tmp_path, capsys, monkeypatch,
                                                                              counting_env_cli):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    results = tmp_path / "results"
    assert main([*COUNTING, "use_cuda=True", f"local_results_path={results}"]) == 2
    assert ("config key 'use_cuda' = True but no CUDA device is available (torch.cuda.is_available() is False)"
            in capsys.readouterr().err)
    assert not results.exists()
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    from preflight import check_host
    check_host({"use_cuda": True, "torch_threads": 1})  # a device: accepted


def test_more_torch_threads_than_cpus_is_a_warning_naming_the_key_and_cpu_count(capsys, monkeypatch):
    import os

    import preflight

    monkeypatch.setattr(preflight, "usable_cpus", lambda: 2)
    preflight.check_host({"use_cuda": False, "torch_threads": 2})
    assert "torch_threads" not in capsys.readouterr().err
    preflight.check_host({"use_cuda": False, "torch_threads": 64})
    assert (f"config key 'torch_threads' = 64 exceeds the 2 CPUs this process may use (os.cpu_count() = "
            f"{os.cpu_count()}): PyTorch will oversubscribe them and run slower") in capsys.readouterr().err


@pytest.mark.parametrize("where", ["results", "results/sacred", "parent"])
@pytest.mark.parametrize("what", ["file", "dangling symlink"])
def test_a_results_path_blocked_by_a_file_or_a_dangling_symlink_names_the_path_and_what_it_is(tmp_path, what, where):
    from preflight import check_writable
    from utils.config import ConfigError

    blocked = tmp_path / {"results": "results", "results/sacred": "results/sacred", "parent": "parent"}[where]
    blocked.parent.mkdir(parents=True, exist_ok=True)
    if what == "file":
        blocked.write_text("x")
    else:
        blocked.symlink_to(tmp_path / "gone")
    results = tmp_path / "parent" / "results" if where == "parent" else tmp_path / "results"
    config = {"local_results_path": str(results), "save_model": False, "evaluate": False, "use_tensorboard": False}
    with pytest.raises(ConfigError) as err:
        check_writable(config)
    message = str(err.value)
    assert message.startswith("config key 'local_results_path': results folder ")
    expected = f"{blocked} is a file, not a folder" if what == "file" else \
        f"{blocked} is a dangling symlink (to {tmp_path / 'gone'})"
    assert message.endswith(expected) and "File exists" not in message
