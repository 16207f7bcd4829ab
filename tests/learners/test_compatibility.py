import pytest
import torch

from learners.compatibility import check_components_fit
from main import main
from tests_support import TINY_INFO, build_learner, random_batch


@pytest.mark.parametrize("mac, agent, learner, keys", [
    ("option_mac", "rnn", "option_q_learner", ("'mac' = 'option_mac'", "'agent' = 'rnn'")),
    ("basic_mac", "option_rnn", "q_learner", ("'mac' = 'basic_mac'", "'agent' = 'option_rnn'")),
    ("basic_mac", "rnn", "option_q_learner", ("'learner' = 'option_q_learner'", "'mac' = 'basic_mac'")),
    ("ldsa_mac", "ldsa", "q_learner", ("'learner' = 'q_learner'", "'mac' = 'ldsa_mac'")),
])
def test_a_mismatch_names_both_keys(mac, agent, learner, keys):
    with pytest.raises(ValueError) as err:
        check_components_fit(mac, agent, learner)
    assert all(key in str(err.value) for key in keys)


@pytest.mark.parametrize("alg", ["qmix", "vdn", "diomix", "diomix_vdn", "ldsa", "diomix_quick", "ldsa_pymarl"])
def test_every_shipped_alg_fits(alg):
    from utils.config import build_config

    config = build_config(alg, "smax_3m", [])
    check_components_fit(config["mac"], config["agent"], config["learner"])


def test_a_mismatch_is_a_config_error_before_anything_is_written(tmp_path, capsys):
    results = tmp_path / "results"
    assert main(["--config=diomix", "--env-config=smax_3m", "with", "agent=rnn", f"local_results_path={results}"]) == 2
    err = capsys.readouterr().err
    assert "'mac' = 'option_mac' and 'agent' = 'rnn' do not fit" in err
    assert not results.exists()


class RecordingMixer(torch.nn.Module):
    """Sums the values like VDN and keeps every MixerInput it was called with."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def forward(self, inputs):
        self.calls.append(inputs)
        return inputs.qs.sum(dim=-1, keepdim=True)


def test_mixers_get_the_joint_choice_and_the_greedy_values():
    """The seam a QPLEX-style mixer needs: one-hots of the chosen actions and each agent's
    greedy value over its available actions, for the online (t) and the target (t+1) mix."""
    torch.manual_seed(0)
    learner, scheme, groups, preprocess = build_learner(TINY_INFO, rnn_hidden_dim=8, mixer="vdn")
    batch = random_batch(scheme, groups, preprocess)
    batch.data["avail_actions"][:, :, 1, 2] = 0
    learner.mixer, learner.target_mixer = RecordingMixer(), RecordingMixer()
    learner.compute_losses(batch)
    (online,), (target,) = learner.mixer.calls, learner.target_mixer.calls
    with torch.no_grad():
        learner.mac.init_hidden(2)
        q = learner.mac.forward(batch).q
    assert torch.equal(online.choices, batch["actions_onehot"][:, :-1])
    assert torch.equal(online.qs, q[:, :-1].gather(3, batch["actions"][:, :-1]).squeeze(3))
    masked = q[:, :-1].masked_fill(batch["avail_actions"][:, :-1] == 0, -torch.inf).max(-1).values
    assert torch.allclose(online.max_qs, masked)
    assert torch.equal(target.choices.sum(-1), torch.ones_like(target.qs))
    assert torch.equal(target.states, batch["state"][:, 1:])


@pytest.mark.parametrize("override, message", [("option_mixer=nope", "config key 'option_mixer': unknown mixer 'nope'"),
                                               ("option_value_loss=nope", "config key 'option_value_loss': unknown value"),
                                               ("option_target=max", "config key 'option_target': unknown value 'max'"),
                                               ("kl_grad_scale=clip", "config key 'kl_grad_scale': unknown value"),
                                               ("gru_impl=cudnn", "config key 'gru_impl': unknown value 'cudnn' "
                                                                  "(valid: fused, nn)")])
def test_a_learner_checks_its_own_keys_before_anything_is_written(tmp_path, capsys, override, message):
    results = tmp_path / "results"
    assert main(["--config=diomix", "--env-config=smax_3m", "with", override, f"local_results_path={results}"]) == 2
    assert message in capsys.readouterr().err
    assert not results.exists()
