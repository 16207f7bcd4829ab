"""Fixtures of the sweep tests."""
import pytest


@pytest.fixture
def local_ray():
    """A Ray on this machine with 2 CPUs (the sweeps under test join it), shut down afterwards."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
