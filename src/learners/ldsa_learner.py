"""LDSALearner: QMIX double-Q TD loss plus LDSA's subtask regularisers (docs/ldsa.md)."""
from __future__ import annotations

import torch

from components.episode_buffer import EpisodeBatch
from learners.q_learner import QLearner, Term
from learners.utils import masked_mean
from modules.agents.output import AgentOutput


def subtask_diversity(phi: torch.Tensor) -> torch.Tensor:
    """D = 1/(K(K-1)) sum_{k,k'} ||phi_k - sg(phi_k')||^2 for ``phi [K, d]`` (0 when K = 1).

    The stop-gradient on the second argument halves the gradient of the symmetric sum, as in
    the reference code; the k = k' terms are 0 in value and gradient.
    """
    k = phi.shape[0]
    diff = phi.unsqueeze(1) - phi.detach().unsqueeze(0)
    return diff.pow(2).sum() / max(k * (k - 1), 1)


def selection_stability(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """H = mean over valid (t-1, t) pairs and agents of sum_k sg(p_{t-1,k}) (-log p_{t,k}).

    ``logits [B, T, N, K]`` of the T transition steps, ``mask [B, T]`` their ``filled`` flags;
    p = softmax(logits), no Gumbel noise. A pair counts when steps t-1 and t are both
    transitions, so of one episode: padding after an episode's end, and in a chunk the final slot
    between two episodes, add nothing to the numerator or the count.
    """
    log_p = logits.log_softmax(dim=-1)
    cross_entropy = -(log_p[:, :-1].exp().detach() * log_p[:, 1:]).sum(dim=-1)
    pair_mask = (mask[:, :-1] * mask[:, 1:]).unsqueeze(-1).expand_as(cross_entropy)
    return masked_mean(cross_entropy, pair_mask)


class LDSALearner(QLearner):
    """Trains an LDSAMAC and a mixer with L = L_TD - lambda_phi D + lambda_h H.

    L_TD is QLearner's 1-step double-Q TD loss, masked over filled transitions; the online and
    the target agents each draw their own Gumbel subtask sample in this forward pass (as both
    reference code bases do), so the learner's selection can differ from the rollout's
    ``options``. H reads the logits of that same online forward pass.
    Target nets, optimiser, guards, sync cadence and checkpoints are QLearner's.
    """

    controller_kinds = ("subtasks",)

    def extra_terms(self, batch: EpisodeBatch, out: AgentOutput, target_out: AgentOutput,
                    mask: torch.Tensor) -> tuple[dict[str, Term], dict[str, float]]:
        """``subtask_diversity`` (weight -lambda_phi) and ``selection_stability`` (lambda_h)."""
        diversity = subtask_diversity(self.mac.agent.subtask_representations())
        stability = selection_stability(out.logits[:, :-1], mask)
        stats = {"subtask_max_share": self._max_share(batch["options"][:, :-1, :, 0], mask)}
        return {"subtask_diversity": (-self.args.lambda_phi, diversity),
                "selection_stability": (self.args.lambda_h, stability)}, stats

    def _max_share(self, options: torch.Tensor, mask: torch.Tensor) -> float:
        """Share of the rollouts' agent-steps (``options [B, T, N]``, ``mask [B, T]``) that went
        to the most used subtask: 1.0 means one subtask did everything."""
        valid = options[mask.bool()]
        counts = torch.bincount(valid.flatten(), minlength=self.args.n_subtasks)
        return (counts.max() / counts.sum().clamp(min=1)).item()
