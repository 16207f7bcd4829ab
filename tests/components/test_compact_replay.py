"""uint8 observation storage on real SMAX 3m episodes: the learner sees (almost) the same batch."""
import numpy as np
import pytest
import torch

from components.episode_buffer import ReplayBuffer
from components.scheme import build_scheme
from runs.builder import build_run
from utils.config import build_config
from utils.logging import Logger, get_console_logger


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    torch.manual_seed(0)
    np.random.seed(0)
    # mixer_init_scale 1: mixers that depend on their inputs, so the losses see the observations
    config = build_config("diomix", "smax_3m", ["rnn_hidden_dim=32", "buffer_size=16", "batch_size=16",
                                                 "buffer_unit=episode", "mixer_init_scale=1.0",
                                                 "use_tensorboard=False",
                                                 f"local_results_path={tmp_path_factory.mktemp('results')}"])
    job = build_run(config, Logger(get_console_logger()), "compact")
    episodes = [job.runner.run(test_mode=False) for _ in range(2)]
    yield job, episodes
    job.runner.close_env()


def test_uint8_observations_change_the_losses_by_under_one_percent(collected):
    job, episodes = collected
    env_info = job.runner.get_env_info()
    extra = type(job.learner.mac).extra_scheme
    buffers = {}
    for dtype in ("float32", "uint8"):
        scheme, groups, preprocess = build_scheme(env_info, extra, dtype)
        buffers[dtype] = ReplayBuffer(scheme, groups, 16, env_info["episode_limit"] + 1, preprocess=preprocess)
        for batch in episodes:
            buffers[dtype].insert_episode_batch(batch)
    assert buffers["uint8"]["obs"].dtype == torch.uint8
    exact, compact = buffers["float32"][0:16], buffers["uint8"][0:16]
    filled = exact["filled"][..., 0].bool()
    assert float((compact["obs"] - exact["obs"]).abs().max()) <= 1 / 254 + 1e-6
    for field in ("state", "actions", "options", "avail_actions", "reward", "terminated", "filled"):
        assert torch.equal(compact[field], exact[field]), field
    learner = job.learner
    with torch.no_grad():
        terms_exact, _ = learner.compute_losses(exact)
        terms_compact, _ = learner.compute_losses(compact)
        learner.mac.init_hidden(16)
        q_exact = learner.mac.forward(exact).q
        learner.mac.init_hidden(16)
        q_compact = learner.mac.forward(compact).q
    for name, value in terms_exact.items():
        assert abs(float(terms_compact[name]) - float(value)) <= 0.01 * abs(float(value)) + 1e-6, name
    agreement = (q_exact.argmax(-1) == q_compact.argmax(-1))[filled].float().mean()
    assert agreement >= 0.98
