"""The GRU over whole training sequences as one autograd node, with a hand-written BPTT backward.

``nn.GRU``'s equations (PyTorch docs), with ``h`` the state entering the step::

    r  = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
    z  = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
    n  = tanh(W_in x + b_in + r * (W_hn h + b_hn))
    h' = (1 - z) * n + z * h

Episode resets as in ``modules.gru.run_gru``: at a step that starts an episode the state
entering it is zero, so nothing flows back through it into the earlier steps.

Why one node: the reset path of ``run_gru`` puts about ten autograd nodes per step into the
graph, each with its own saved tensors and dispatch in the backward. Here the forward is a loop
of six in-place ops per step over preallocated buffers, and the backward four ops per step plus
one matmul over all steps for each weight gradient.

Layouts (time-major inside, so that a step's buffers are contiguous ``[R, k]`` blocks; only the
outputs are written batch first):
- The hidden-side gates run in the order (n, r, z) (``W_hh`` rolled by H rows), so that one
  matmul per step yields ``W_hn h + b_hn`` next to the r and z pre-activations, already summed
  with their input projections, and the two sigmoid gates are one contiguous block.
- The backward's per-step gradients ``dg [T, R, 5H]`` are (d gh_n, d a_r, d a_z, d a_n, dh * z),
  so the input-side gradients (r, z, n) and the hidden-side ones (n, r, z) are both one
  contiguous slice: each weight gradient is a single matmul over all steps and rows.
"""
from __future__ import annotations

import torch
import torch.nn as nn
from torch.autograd.function import FunctionCtx, once_differentiable


def gru_sequence(rnn: nn.GRU, x: torch.Tensor, h0: torch.Tensor,
                 resets: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """``GRUSequence`` on ``rnn``'s own parameters (one layer, batch first).

    ``x [R, T, In]``, ``h0 [R, H]``, ``resets [R, T]`` (bool or 0/1; None: no resets) ->
    ``(outputs [R, T, H], h_T [R, H])``.
    """
    return GRUSequence.apply(x, h0, resets, rnn.weight_ih_l0, rnn.weight_hh_l0, rnn.bias_ih_l0, rnn.bias_hh_l0)


class GRUSequence(torch.autograd.Function):
    """``forward(x [R, T, In], h0 [R, H], resets [R, T] | None, w_ih [3H, In], w_hh [3H, H],
    b_ih [3H], b_hh [3H]) -> (outputs [R, T, H], h_T [R, H])``; gate blocks in nn.GRU's (r, z, n)
    order. ``resets[i, t]`` true: the state entering step t of row i is zero (h0 too at t = 0)."""

    @staticmethod
    def forward(ctx: FunctionCtx, x: torch.Tensor, h0: torch.Tensor, resets: torch.Tensor | None,
                w_ih: torch.Tensor, w_hh: torch.Tensor, b_ih: torch.Tensor,
                b_hh: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        rows, steps, _ = x.shape
        hid = h0.shape[1]
        # keep [T, R, 1]: 0 where the state entering the step is reset
        keep = None if resets is None else (1 - resets.to(x.dtype)).t().contiguous().unsqueeze(-1)
        w_hh_nrz = w_hh.roll(hid, 0)
        # pre [T, R, 4H] = (b_hn, gi_r + b_hr, gi_z + b_hz, gi_n): the first 3H are the input of the
        # step's addmm (the n block holds only b_hn: r multiplies W_hn h + b_hn, not gi_n)
        pre = x.new_empty(steps * rows, 4 * hid)
        bias = torch.cat([b_ih[: 2 * hid] + b_hh[: 2 * hid], b_ih[2 * hid:]])
        torch.addmm(bias, x.transpose(0, 1).reshape(steps * rows, -1), w_ih.t(), out=pre[:, hid:])
        pre[:, :hid] = b_hh[2 * hid:]
        pre = pre.view(steps, rows, 4 * hid)
        gates = x.new_empty(steps, rows, 4 * hid)  # (gh_n, r, z, n) per step, for the backward
        h_in = x.new_empty(steps, rows, hid)  # the state entering each step (after its reset)
        out = x.new_empty(rows, steps, hid)
        # the per-step views taken apart once (one C++ call each) rather than indexed in the loop
        pres, gs, h_ins, outs = pre.unbind(0), gates.unbind(0), h_in.unbind(0), out.unbind(1)
        keeps = (None,) * steps if keep is None else keep.unbind(0)
        w_hh_t, h = w_hh_nrz.t(), h0
        for t in range(steps):
            if keeps[t] is not None:
                h = torch.mul(h, keeps[t], out=h_ins[t])
            g = gs[t]
            torch.addmm(pres[t][:, : 3 * hid], h, w_hh_t, out=g[:, : 3 * hid])
            g[:, hid: 3 * hid].sigmoid_()  # r and z, one block
            n = torch.addcmul(pres[t][:, 3 * hid:], g[:, hid: 2 * hid], g[:, :hid], out=g[:, 3 * hid:]).tanh_()
            h = torch.lerp(n, h, g[:, 2 * hid: 3 * hid], out=outs[t])  # (1 - z) n + z h
        if keep is None:  # the loop read h from out: one copy here instead of one per step
            h_in[0] = h0
            h_in[1:] = out[:, :-1].transpose(0, 1)
        ctx.save_for_backward(x, keep, w_ih, w_hh_nrz, gates, h_in)
        # a clone: an output that is a view of another output would confuse autograd
        return out, h.clone()

    @staticmethod
    @once_differentiable
    def backward(ctx: FunctionCtx, d_out: torch.Tensor,
                 d_last: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        """``d_out [R, T, H]``, ``d_last [R, H]`` -> the gradients of forward's inputs (None for resets)."""
        x, keep, w_ih, w_hh_nrz, gates, h_in = ctx.saved_tensors
        steps, rows, hid = h_in.shape
        gh_n, r, z, n = gates.split(hid, -1)
        # The factors of the chain rule that do not depend on dh, for all steps at once, block by
        # block under dg's (a_* are the pre-activations, h the state entering the step):
        #   d gh_n = d a_n * r,  d a_r = d a_n * gh_n r (1 - r),  d a_z = dh * (h - n) z (1 - z),
        #   d a_n = dh * (1 - z)(1 - n^2),  and dh * z (the gradient into h through z h)
        coef = torch.cat([r, gh_n * r * (1 - r), (h_in - n) * z * (1 - z), (1 - z) * (1 - n * n), z], -1)
        dg = gates.new_empty(steps, rows, 5 * hid)
        dgs, coefs, d_outs = dg.unbind(0), coef.unbind(0), d_out.unbind(1)
        keeps = None if keep is None else keep.unbind(0)
        dh = d_outs[-1] + d_last
        for t in range(steps - 1, -1, -1):
            g, c = dgs[t], coefs[t]
            # d a_z, d a_n, dh * z from dh; then d gh_n, d a_r from d a_n
            torch.mul(dh.unsqueeze(1), c[:, 2 * hid:].view(rows, 3, hid), out=g[:, 2 * hid:].view(rows, 3, hid))
            torch.mul(g[:, 3 * hid: 4 * hid].unsqueeze(1), c[:, : 2 * hid].view(rows, 2, hid),
                      out=g[:, : 2 * hid].view(rows, 2, hid))
            d_in = torch.addmm(g[:, 4 * hid:], g[:, : 3 * hid], w_hh_nrz)  # into the state entering step t
            if t > 0:  # a reset at t (keep 0) cuts the gradient into step t - 1
                dh = (d_outs[t - 1] + d_in) if keeps is None else torch.addcmul(d_outs[t - 1], d_in, keeps[t])
        d_h0 = d_in if keeps is None else d_in * keeps[0]
        d_gi = dg[..., hid: 4 * hid].reshape(steps * rows, 3 * hid)  # (r, z, n), as w_ih's rows
        d_gh = dg[..., : 3 * hid].reshape(steps * rows, 3 * hid)  # (n, r, z), as w_hh_nrz's rows
        need = ctx.needs_input_grad
        d_x = (d_gi @ w_ih).view(steps, rows, -1).transpose(0, 1) if need[0] else None
        d_w_ih = d_gi.t() @ x.transpose(0, 1).reshape(steps * rows, -1) if need[3] else None
        d_w_hh = (d_gh.t() @ h_in.view(steps * rows, hid)).roll(-hid, 0) if need[4] else None
        d_b_ih = d_gi.sum(0) if need[5] else None
        d_b_hh = d_gh.sum(0).roll(-hid, 0) if need[6] else None
        return d_x, d_h0 if need[1] else None, None, d_w_ih, d_w_hh, d_b_ih, d_b_hh
