"""LDSAAgent: dynamic subtask selection and subtask-conditioned Q heads (Yang et al., NeurIPS 2022).

See docs/ldsa.md for the architecture and how it maps onto the two reference code bases.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

# The JAX port of LDSA leaves its orthogonal inits commented out, so it trains with flax's
# Dense defaults: lecun_linear_.
from modules.agents.output import AgentOutput
from modules.gru import run_gru
from modules.init import init_gru_, lecun_linear_


def straight_through_onehot(scores: torch.Tensor) -> torch.Tensor:
    """Hard one-hot of ``argmax scores [..., K]`` whose gradient is that of ``softmax(scores)``
    (temperature 1): forward value exactly one-hot, backward through the soft sample."""
    soft = scores.softmax(dim=-1)
    hard = F.one_hot(soft.argmax(dim=-1), scores.shape[-1]).to(soft.dtype)
    return hard - soft.detach() + soft


def select_subtasks(logits: torch.Tensor, test_mode: bool, generator: torch.Generator | None = None) -> torch.Tensor:
    """One-hot subtask choice ``[..., K]`` from ``logits [..., K]``.

    Training: hard Gumbel-softmax (tau 1, straight-through), noise drawn afresh on every call
    from ``generator`` (None: torch's global RNG). Test: argmax, no gradient to the logits.
    """
    if test_mode:
        return F.one_hot(logits.argmax(dim=-1), logits.shape[-1]).to(logits.dtype)
    gumbel = -torch.empty_like(logits).exponential_(generator=generator).log()
    return straight_through_onehot(logits + gumbel)


class LDSAAgent(nn.Module):
    """LDSA's parameter-shared agent.

    Two GRU streams read the same input ``[BN, T, input_shape]``:
      - trajectory encoder ``Linear(in, H) -> ReLU -> GRU(H) -> Linear(H, d)`` gives e_i;
      - policy trunk ``Linear(in, H) -> ReLU -> GRU(H)`` gives g_i.
    Subtask representations phi = tanh(MLP(I_K)) ``[K, d]`` (MLP: Linear(K, d), ReLU,
    Linear(d, d)) do not depend on the input. Selection logits are ``e_i . phi_k``.
    A hypernetwork decoder on the *detached* phi gives per-subtask heads
    ``Q^k = g W_k + b_k`` (``W_k = Linear(d, H*A)(phi_k)``, ``b_k = Linear(d, A)(phi_k)``), and
    the agent's Q is the selected head ``sum_k onehot_k Q^k``: the decoder never moves phi,
    the straight-through selection does.

    ``forward`` returns AgentOutput(q [BN, T, A] of the selected head, hidden [1, BN, 2H] (the
    trajectory encoder's GRU state, then the policy trunk's), logits [BN, T, K] = e_i . phi_k,
    selection [BN, T, K]).
    """

    kind = "subtasks"

    def __init__(self, input_shape: int, n_actions: int, hidden_dim: int, n_subtasks: int, subtask_dim: int):
        super().__init__()
        if n_subtasks < 1:
            raise ValueError(f"config key 'n_subtasks' must be at least 1, got {n_subtasks}")
        self.n_actions = n_actions
        self.hidden_dim = hidden_dim
        self.n_subtasks = n_subtasks
        self.traj_fc = nn.Linear(input_shape, hidden_dim)
        self.traj_rnn = nn.GRU(hidden_dim, hidden_dim, batch_first=True)
        self.traj_out = nn.Linear(hidden_dim, subtask_dim)
        self.policy_fc = nn.Linear(input_shape, hidden_dim)
        self.policy_rnn = nn.GRU(hidden_dim, hidden_dim, batch_first=True)
        self.subtask_fc1 = nn.Linear(n_subtasks, subtask_dim)
        self.subtask_fc2 = nn.Linear(subtask_dim, subtask_dim)
        self.hyper_w = nn.Linear(subtask_dim, hidden_dim * n_actions)
        self.hyper_b = nn.Linear(subtask_dim, n_actions)
        for module in self.modules():
            if isinstance(module, nn.Linear):
                lecun_linear_(module)
        init_gru_(self.traj_rnn)
        init_gru_(self.policy_rnn)

    def parameter_groups(self) -> dict[str, list[nn.Module]]:
        """The modules by role, for the learner's gradient diagnostics."""
        return {"trajectory_encoder": [self.traj_fc, self.traj_rnn, self.traj_out],
                "policy_trunk": [self.policy_fc, self.policy_rnn],
                "subtasks": [self.subtask_fc1, self.subtask_fc2], "decoder": [self.hyper_w, self.hyper_b]}

    def init_hidden(self, batch_size: int) -> torch.Tensor:
        """Zero state ``[1, batch_size, 2H]`` of both GRU streams."""
        return self.traj_fc.weight.new_zeros(1, batch_size, 2 * self.hidden_dim)

    def subtask_representations(self) -> torch.Tensor:
        """phi ``[K, d]`` in [-1, 1]: the encoder applied to the K one-hots."""
        eye = torch.eye(self.n_subtasks, device=self.subtask_fc1.weight.device)
        return torch.tanh(self.subtask_fc2(torch.relu(self.subtask_fc1(eye))))

    def encode(self, inputs: torch.Tensor, hidden: torch.Tensor,
               starts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(e [BN, T, d], g [BN, T, H], hidden [1, BN, 2H])`` from ``inputs [BN, T, in]``; both
        streams restart from zero at ``starts [BN, T]`` (see ``run_gru``)."""
        h_traj, h_policy = hidden.split(self.hidden_dim, dim=-1)
        traj, h_traj = run_gru(self.traj_rnn, torch.relu(self.traj_fc(inputs)), h_traj.contiguous(), starts)
        g, h_policy = run_gru(self.policy_rnn, torch.relu(self.policy_fc(inputs)), h_policy.contiguous(), starts)
        return self.traj_out(traj), g, torch.cat([h_traj, h_policy], dim=-1)

    def subtask_heads(self, g: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
        """Per-subtask Q ``[BN, T, K, A]`` from trunk features ``g [BN, T, H]`` and ``phi [K, d]``
        (detached here: the decoder's loss gradient must not shape the representations)."""
        phi = phi.detach()
        weights = self.hyper_w(phi).view(self.n_subtasks, self.hidden_dim, self.n_actions)
        return torch.einsum("nth,kha->ntka", g, weights) + self.hyper_b(phi)

    def forward(self, inputs: torch.Tensor, hidden: torch.Tensor, starts: torch.Tensor | None = None,
                test_mode: bool = False, generator: torch.Generator | None = None) -> AgentOutput:
        """Run ``inputs [BN, T, in]`` from ``hidden [1, BN, 2H]``, restarting at ``starts [BN, T]``;
        Gumbel subtask samples in training, argmax in ``test_mode``."""
        e, g, hidden = self.encode(inputs, hidden, starts)
        phi = self.subtask_representations()
        logits = e @ phi.T
        selection = select_subtasks(logits, test_mode, generator)
        q = (selection.unsqueeze(-1) * self.subtask_heads(g, phi)).sum(dim=-2)
        return AgentOutput(q, hidden, logits=logits, selection=selection)
