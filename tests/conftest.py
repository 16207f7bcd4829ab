"""Fixtures shared by the whole suite."""
import pytest
import torch

from tests_support import CountingEnv

# As config/default.yaml's torch_threads: intra-op threads only slow these tiny networks down.
torch.set_num_threads(1)


@pytest.fixture
def counting_env_cls():
    return CountingEnv
