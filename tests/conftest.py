"""Fixtures shared by the whole suite."""
import functools

import pytest
import torch

import main as main_module
from envs import REGISTRY as env_registry
from tests_support import CountingEnv
from utils.config import CONFIG_DIR, build_config

# As config/default.yaml's torch_threads: intra-op threads only slow these tiny networks down.
torch.set_num_threads(1)


@pytest.fixture
def counting_env_cls():
    return CountingEnv


@pytest.fixture
def counting_env_cli(tmp_path, monkeypatch):
    """Make ``main.main([... "--env-config=counting" ...])`` run on CountingEnv: 5-step
    episodes that end by the time limit, with the real default.yaml and alg configs."""
    config_dir = tmp_path / "config"
    (config_dir / "envs").mkdir(parents=True)
    (config_dir / "default.yaml").symlink_to(CONFIG_DIR / "default.yaml")
    (config_dir / "algs").symlink_to(CONFIG_DIR / "algs")
    (config_dir / "envs" / "counting.yaml").write_text("env: counting\nenv_args: {}\n")
    monkeypatch.setattr(main_module, "build_config", functools.partial(build_config, config_dir=config_dir))
    monkeypatch.setitem(env_registry, "counting",
                        lambda batch_size, **kw: CountingEnv(batch_size, [5] * batch_size, [True] * batch_size))
