import pytest
import torch

from learners.grad_diagnostics import adam_scales, mixer_slope, term_gradient_stats


def terms_of(x, y, c):
    """L1 = x . c (grad c on x, 0 on y) and L2 = (x . x) y (grad 2 x y on x, |x|^2 on y), weighted 2 and 0.5."""
    return {"one": (2.0, (x * c).sum()), "two": (0.5, (x * x).sum() * y[0])}


def toy():
    """Two groups, x [2] and y [1], and the two weighted terms of ``terms_of``."""
    x = torch.nn.Parameter(torch.tensor([1.0, 2.0]))
    y = torch.nn.Parameter(torch.tensor([3.0]))
    c = torch.tensor([0.5, -1.0])
    return x, y, c, terms_of(x, y, c)


def test_norms_and_shares_of_each_weighted_term_per_group():
    x, y, c, terms = toy()
    stats = term_gradient_stats(terms, {"x": [x], "y": [y]}, clip=1.0, optimiser=torch.optim.SGD([x, y], lr=0.1))
    assert not any(key.startswith("diag_adam_share") for key in stats)  # no Adam moments: no Adam shares
    g_one_x = 2.0 * c                                  # [1, -2]
    g_two_x = 0.5 * 2 * x.detach() * 3.0              # [3, 6]
    g_two_y = torch.tensor([0.5 * 5.0])
    assert stats["diag_grad_one_x"] == pytest.approx(float(g_one_x.norm()))
    assert stats["diag_grad_two_x"] == pytest.approx(float(g_two_x.norm()))
    assert stats["diag_grad_one_y"] == 0.0
    assert stats["diag_grad_two_y"] == pytest.approx(2.5)
    g_x = g_one_x + g_two_x
    assert stats["diag_share_one_x"] == pytest.approx(float(g_one_x @ g_x / (g_x @ g_x)))
    assert stats["diag_share_one_x"] + stats["diag_share_two_x"] == pytest.approx(1.0)
    assert stats["diag_share_two_y"] == pytest.approx(1.0)
    total = (g_x.norm() ** 2 + g_two_y.norm() ** 2).sqrt()
    assert stats["diag_grad_total"] == pytest.approx(float(total))
    assert stats["diag_clip_scale"] == pytest.approx(1.0 / float(total))
    # the graph is kept: the update's own backward still runs
    sum(w * v for w, v in terms.values()).backward()
    assert torch.allclose(x.grad, g_x)


def test_adam_share_uses_the_second_moments_and_waits_for_them():
    x, y, _, terms = toy()
    optimiser = torch.optim.Adam([x, y], lr=0.1)
    assert adam_scales(optimiser, [x, y]) is None
    assert "diag_adam_share_one_x" not in term_gradient_stats(terms, {"x": [x], "y": [y]}, 1.0, optimiser)
    optimiser.zero_grad()
    ((x * torch.tensor([10.0, 0.1])).sum() + y.sum()).backward()  # x's entries: very different second moments
    optimiser.step()
    c = torch.tensor([0.5, -1.0])
    terms = terms_of(x, y, c)
    stats = term_gradient_stats(terms, {"x": [x], "y": [y]}, 1.0, optimiser)
    scale = 1.0 / (optimiser.state[x]["exp_avg_sq"] / (1 - 0.999)).sqrt().add(1e-8)
    g_one, g_two = 2.0 * c, 0.5 * 2 * x.detach() * y.detach()
    p_one, p_all = g_one * scale, (g_one + g_two) * scale
    assert stats["diag_adam_share_one_x"] == pytest.approx(float(p_one @ p_all / (p_all @ p_all)), rel=1e-5)
    # Adam's scaling changes which term dominates: not the plain share
    assert stats["diag_adam_share_one_x"] != pytest.approx(stats["diag_share_one_x"], rel=1e-2)
    assert stats["diag_adam_share_one_x"] + stats["diag_adam_share_two_x"] == pytest.approx(1.0)


def test_mixer_slope_is_the_mean_gradient_of_the_mixed_value_per_agent():
    inputs = torch.randn(2, 3, 4, requires_grad=True)
    weights = torch.tensor([1.0, -2.0, 3.0, 0.5])
    mask = torch.tensor([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    assert mixer_slope(inputs.sum(-1), inputs, mask) == pytest.approx(1.0)  # VDN
    assert mixer_slope((inputs * weights).sum(-1), inputs, mask) == pytest.approx(1.625)
    masked = (inputs * weights).sum(-1) * torch.tensor([1.0, 1.0, 100.0])  # only unmasked slots may count
    assert mixer_slope(masked, inputs, mask) == pytest.approx(1.625)
