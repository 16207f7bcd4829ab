from types import SimpleNamespace

import torch

from modules.mixers.input import MixerInput
from modules.mixers.qmix import QMixer
from modules.mixers.vdn import VDNMixer

ARGS = SimpleNamespace(mixing_embed_dim=8, hypernet_embed=16, mixer_init_scale=1.0)


def mix(mixer, qs, states):
    """VDN and QMIX read only the values and the state."""
    return mixer(MixerInput(qs, states, torch.zeros(*qs.shape, 2), torch.zeros_like(qs)))


def test_vdn_is_the_sum():
    qs = torch.randn(4, 7, 3)
    assert torch.allclose(mix(VDNMixer(3, 5), qs, torch.randn(4, 7, 5)), qs.sum(-1, keepdim=True))


def test_qmix_shape_and_monotone_in_every_agent():
    torch.manual_seed(0)
    mixer = QMixer(3, 5, ARGS)
    qs = torch.randn(64, 6, 3, requires_grad=True)
    states = torch.randn(64, 6, 5)
    q_tot = mix(mixer, qs, states)
    assert q_tot.shape == (64, 6, 1)
    (grad,) = torch.autograd.grad(q_tot.sum(), qs)
    assert (grad >= 0).all() and (grad > 0).any()


def test_qmix_depends_on_state():
    torch.manual_seed(1)
    mixer = QMixer(2, 4, ARGS)
    qs = torch.ones(1, 1, 2)
    assert not torch.allclose(mix(mixer, qs, torch.zeros(1, 1, 4)), mix(mixer, qs, torch.ones(1, 1, 4)))


def test_qmix_small_init_scale_gives_near_zero_q_tot():
    mixer = QMixer(3, 5, SimpleNamespace(mixing_embed_dim=8, hypernet_embed=16, mixer_init_scale=0.001))
    assert mix(mixer, torch.randn(10, 1, 3) * 10, torch.randn(10, 1, 5)).abs().max() < 1e-3
