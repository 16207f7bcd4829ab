import pytest
import torch

from components.episode_buffer import ReplayBuffer
from controllers import REGISTRY as mac_registry
from controllers.ldsa_controller import LDSAMAC
from envs import REGISTRY as env_registry
from components.scheme import build_scheme
from runners.episode_runner import EpisodeRunner
from tests_support import RecordingLogger, make_args


@pytest.fixture
def runner(monkeypatch, counting_env_cls):
    lengths, truncate = [2, 4, 5], [False, False, True]
    monkeypatch.setitem(env_registry, "counting",
                        lambda batch_size, **kw: counting_env_cls(batch_size, lengths[:batch_size], truncate[:batch_size]))
    settings = dict(env="counting", env_args={}, batch_size_run=3, test_nepisode=3, runner_log_interval=0,
                    rnn_hidden_dim=8, n_subtasks=3, subtask_dim=4, mac="ldsa_mac", agent="ldsa")
    runner = EpisodeRunner(make_args(**settings), RecordingLogger())
    info = runner.get_env_info()
    args = make_args(**settings, **{k: info[k] for k in ("n_agents", "n_actions", "obs_shape", "state_shape")})
    scheme, groups, preprocess = build_scheme(info, LDSAMAC.extra_scheme)
    torch.manual_seed(0)
    mac = mac_registry[args.mac](scheme, groups, args)
    buffer = ReplayBuffer(scheme, groups, 10, info["episode_limit"] + 1, preprocess=preprocess)
    runner.setup(buffer.scheme, groups, preprocess, mac, torch.device("cpu"))
    return runner, mac


def test_options_field_matches_diomix_format():
    field = LDSAMAC.extra_scheme["options"]
    assert field == {"vshape": (1,), "group": "agents", "dtype": torch.long}
    assert LDSAMAC.executing_option_field == "options"


def test_test_rollout_records_the_argmax_subtask_of_each_step(runner):
    runner, mac = runner
    batch = runner.run(test_mode=True)
    assert batch["options"].dtype == torch.long and batch["options"].shape == (3, 6, 2, 1)
    # replaying the whole episodes in one sequence call gives the same argmax subtasks and the
    # actions greedy on those subtasks' heads
    with torch.no_grad():
        mac.init_hidden(3)
        out = mac.forward(batch, test_mode=True)
    filled = batch["filled"][:, :, 0].bool()
    assert torch.equal(batch["options"][..., 0][filled], out.logits.argmax(-1)[filled])
    q = out.q.masked_fill(batch["avail_actions"] == 0, -float("inf"))
    assert torch.equal(batch["actions"][..., 0][filled], q.argmax(-1)[filled])


def test_training_rollout_samples_subtasks_with_gumbel_noise(runner):
    runner, mac = runner
    with torch.no_grad():
        # equal logits for every subtask: the argmax would always pick subtask 0
        mac.agent.traj_out.weight.zero_()
    seen = torch.zeros(3)
    for _ in range(10):
        batch = runner.run(test_mode=False)
        filled = batch["filled"][:, :, 0].bool()
        seen += torch.bincount(batch["options"][..., 0][filled].flatten(), minlength=3)
    assert (seen / seen.sum() > 0.2).all()
    test_batch = runner.run(test_mode=True)
    assert (test_batch["options"] == 0).all()


def test_step_outputs_have_per_env_layout(runner):
    runner, mac = runner
    batch = runner.run(test_mode=True)
    mac.init_hidden(3)
    out = mac.forward(batch, t=0, test_mode=True)
    assert out.q.shape == (3, 2, 3) and out.logits.shape == (3, 2, 3) and out.selection.shape == (3, 2, 3)
    assert mac.hidden_states.shape == (1, 6, 16)
    assert mac.forward(batch, t=1, test_mode=True).q.shape == (3, 2, 3)
