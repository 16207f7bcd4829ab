"""OptionQLearner: DIOMIX's joint update of the agents, Phi (action mixer) and Psi (option mixer)."""
from __future__ import annotations

import copy
from types import SimpleNamespace

import torch
import torch.nn.functional as F

from components.episode_buffer import EpisodeBatch
from learners.grad_diagnostics import mixer_slope
from learners.option_losses import individual_option_advantage, mix_at_options, option_kl_loss_eq5, option_loss_eq3
from learners.q_learner import QLearner, Term
from learners.utils import masked_mean, one_step_targets, scale_gradient
from modules.agents.output import AgentOutput
from modules.mixers import REGISTRY as mixer_registry

OPTION_VALUE_LOSSES = ("advantage", "q")
# how L_lambda's gradient reaches the agent: as eq. 7 has it, or scaled by Psi's mean slope
KL_GRAD_SCALES = ("none", "option_mixer_slope")
# omega_{t+1} in eq. 3's bootstrap: the option the agent stored (ran) at t+1, or the target's greedy one
OPTION_TARGETS = ("stored", "greedy")


def option_mixer_name(args: SimpleNamespace) -> str:
    """Psi's registry name: ``option_mixer``, or by default the class of Phi, where VDN gets a
    V(s) term (vdn_state) because a sum of advantages A^i <= 0 cannot fit positive returns."""
    if args.option_mixer:
        name = args.option_mixer
    else:
        name = "vdn_state" if args.mixer == "vdn" else args.mixer
    if name not in mixer_registry:
        raise ValueError(f"config key 'option_mixer': unknown mixer '{name}' (valid: {', '.join(sorted(mixer_registry))})")
    return name


def at_option(values: torch.Tensor, options: torch.Tensor) -> torch.Tensor:
    """``values [B, T, N, O, A]`` at ``options [B, T, N, 1]`` -> ``[B, T, N, A]``."""
    index = options[..., None].expand(*options.shape[:-1], 1, values.shape[-1])
    return torch.gather(values, 3, index).squeeze(3)


def option_diagnostics(q_options: torch.Tensor, executing: torch.Tensor, stored_next: torch.Tensor,
                       target_greedy_next: torch.Tensor, mask: torch.Tensor, pair_mask: torch.Tensor,
                       kappa: float) -> dict[str, float]:
    """What the option head has learnt, over a batch's transitions (``mask [B, T]``):

    ``q_options [B, T+1, N, O]`` (online), ``executing``, ``stored_next``, ``target_greedy_next``
    ``[B, T, N, 1]`` (omega_t, the stored omega_{t+1}, the target's greedy omega_{t+1});
    ``pair_mask [B, T]`` marks the (t, t+1) pairs of L_lambda.
      ``diag_option_q_spread``: max - min of Q_Omega^i(h_t) over options,
      ``diag_option_entropy``: entropy (nats) of softmax(Q_Omega^i(h_t) / kappa),
      ``diag_option_executed_greedy_share``: share of omega_t that are the online argmax at h_t;
          there A^i(h_t, omega_t) is identically 0, so L_Omega gives the option head no gradient,
      ``diag_option_greedy_switch_rate``: share of L_lambda's pairs whose online argmax changes
          from h_t to h_{t+1}, on the replayed (exploring) trajectories,
      ``diag_option_stored_next_greedy_share``: share of stored omega_{t+1} that are the target's argmax.
    """
    now = q_options[:, :-1]
    agent_mask = mask[..., None].expand(now.shape[:-1])
    greedy_now = now.argmax(dim=-1, keepdim=True)
    log_p = F.log_softmax(now / kappa, dim=-1)
    entropy = -(log_p.exp() * log_p).sum(dim=-1)
    switches = (q_options[:, 1:].argmax(dim=-1) != now.argmax(dim=-1)).float()
    return {
        "diag_option_q_spread": masked_mean(now.max(dim=-1).values - now.min(dim=-1).values, agent_mask).item(),
        "diag_option_entropy": masked_mean(entropy, agent_mask).item(),
        "diag_option_executed_greedy_share": masked_mean((executing == greedy_now)[..., 0].float(), agent_mask).item(),
        "diag_option_greedy_switch_rate": masked_mean(switches, pair_mask[..., None].expand(switches.shape)).item(),
        "diag_option_stored_next_greedy_share":
            masked_mean((stored_next == target_greedy_next)[..., 0].float(), agent_mask).item(),
    }


class OptionQLearner(QLearner):
    """Minimises L = L_TD + beta_omega L_Omega + beta_lambda L_lambda (eq. 7) with one optimiser
    over the OptionMAC's agent, Phi (``mixer``) and Psi (``option_mixer``); one target copy of
    all three, synced every ``target_update_interval`` updates as QLearner does.

    Per transition t of a batch ``[B, T+1]``, in Algorithm 1's tuple (tau_t, omega_t, u_t, r_t,
    tau_{t+1}) where omega_t = ``prev_options[t]`` executed u_t and omega_{t+1} = ``options[t]``
    (chosen at t, line 8) executes u_{t+1}:
      L_TD     (eq. 6): Phi(Q^i(h_t, omega_t, u_t); s_t) vs
                        r_t + gamma (1-d_t) PhiBar(QBar^i(hBar_{t+1}, omega_{t+1}, u*_{t+1}); s_{t+1}),
                        u* = online argmax over available actions (double Q): QLearner's TD term
                        on the action values at omega_t and at omega_{t+1}.
      L_Omega  (eq. 3): Psi(A^i(h_t, omega_t); s_t) vs
                        r_t + gamma (1-d_t) PsiBar(ABar^i(hBar_{t+1}, omega_{t+1}); s_{t+1}).
                        ``option_value_loss=q`` mixes Q_Omega^i instead of A^i (figure 7);
                        ``option_target=greedy`` bootstraps on argmax_o QBar_Omega^i(hBar_{t+1}, o)
                        instead of the stored omega_{t+1} (where ABar^i is then 0).
      L_lambda (eq. 5): sum_i KL(softmax(Q_Omega^i(h_t)/kappa) || softmax(Q_Omega^i(h_{t+1})/kappa))
                        over pairs of consecutive transitions of one episode.
                        ``kl_grad_scale=option_mixer_slope`` multiplies its gradient (not its value)
                        by Psi's mean slope |dA_tot/dA^i|, the factor by which eq. 3's error reaches
                        the agents, so that the two option terms move the agent in the ratio of
                        their betas (docs/diomix.md, "Why the options freeze").
    Both TD terms read the same pairing, so omega_{t+1} always exists: it is stored at every
    transition, the last one of a truncated episode included. Episodes may start mid-row (the
    chunk unit): slot t+1 is then still t's own next slot, since each episode's final slot
    (``filled = 0``) follows its last transition.
    """

    controller_kinds = ("options",)

    @classmethod
    def check_config(cls, config: dict) -> None:
        """``option_value_loss``, ``option_target``, ``kl_grad_scale`` and ``option_mixer`` must name what exists."""
        for key, valid in (("option_value_loss", OPTION_VALUE_LOSSES), ("option_target", OPTION_TARGETS),
                           ("kl_grad_scale", KL_GRAD_SCALES)):
            if config[key] not in valid:
                raise ValueError(f"config key '{key}': unknown value '{config[key]}' (valid: {', '.join(valid)})")
        option_mixer_name(SimpleNamespace(**config))

    def __init__(self, mac, logger, args: SimpleNamespace):
        self.check_config(vars(args))
        # Psi exists before QLearner builds the optimiser over ``modules()``.
        self.option_mixer = mixer_registry[option_mixer_name(args)](args.n_agents, args.state_shape, args)
        self.target_option_mixer = copy.deepcopy(self.option_mixer)
        super().__init__(mac, logger, args)

    def chosen_action_values(self, batch: EpisodeBatch, out: AgentOutput) -> torch.Tensor:
        """``Q(h_t, omega_t, .)``: u_t ran under omega_t = ``prev_options[t]``."""
        return at_option(out.q[:, :-1], batch["prev_options"][:, :-1])

    def next_action_values(self, batch: EpisodeBatch, q: torch.Tensor) -> torch.Tensor:
        """``Q(h_{t+1}, omega_{t+1}, .)``: u_{t+1} runs under omega_{t+1} = ``options[t]``."""
        return at_option(q[:, 1:], batch["options"][:, :-1])

    def _option_values(self, q_options: torch.Tensor) -> torch.Tensor:
        """What Psi mixes: A^i (Definition 1) or, for the figure-7 ablation, Q_Omega^i."""
        if self.args.option_value_loss == "advantage":
            return individual_option_advantage(q_options)
        return q_options

    def option_targets(self, batch: EpisodeBatch, target_out: AgentOutput) -> tuple[torch.Tensor, torch.Tensor]:
        """Eq. 3's targets ``y_t = r_t + gamma (1-d_t) PsiBar(ABar^i(hBar_{t+1}, omega_{t+1}); s_{t+1})``
        ``[B, T]``, with omega_{t+1} per ``option_target``, and the target's greedy options at t+1
        ``[B, T, N, 1]``."""
        with torch.no_grad():
            next_values = self._option_values(target_out.option_q[:, 1:])
            greedy_next = target_out.option_q[:, 1:].argmax(dim=-1, keepdim=True)
            bootstrap = batch["options"][:, :-1] if self.args.option_target == "stored" else greedy_next
            _, next_tot = mix_at_options(self.target_option_mixer, next_values, bootstrap, batch["state"][:, 1:])
            targets = one_step_targets(batch["reward"][:, :-1, 0], batch["terminated"][:, :-1, 0].float(),
                                       next_tot, self.args.gamma)
        return targets, greedy_next

    def extra_terms(self, batch: EpisodeBatch, out: AgentOutput, target_out: AgentOutput,
                    mask: torch.Tensor) -> tuple[dict[str, Term], dict[str, float]]:
        """L_Omega (eq. 3, ``option_loss_eq3``) and L_lambda (eqs. 4-5, ``option_kl_loss_eq5``), weighted by
        beta_omega and beta_lambda."""
        args = self.args
        executing = batch["prev_options"][:, :-1]
        filled = batch["filled"][..., 0].float()
        pairs = filled[:, :-1] * filled[:, 1:]

        # eq. 3 on Algorithm 1's tuple: r_t was earned under omega_t, tau' continues under omega_{t+1}
        omega_targets, greedy_next = self.option_targets(batch, target_out)
        omega = option_loss_eq3(self._option_values(out.option_q[:, :-1]), executing, batch["state"][:, :-1],
                                omega_targets, mask, self.option_mixer)

        # eqs. 4-5: never across an episode end or into padding
        scaled = args.kl_grad_scale == "option_mixer_slope"
        # Psi's slope, once per update: the KL's factor and a diagnostic (none without a backward)
        wanted = omega.a_tot.requires_grad and (scaled or self.diagnosing)
        slope = mixer_slope(omega.a_tot, omega.chosen, mask) if wanted else None
        kl_input = scale_gradient(out.option_q, slope) if scaled and slope is not None else out.option_q
        loss_lambda = option_kl_loss_eq5(kl_input, pairs, args.kappa)

        stats = {
            "option_td_error_abs": masked_mean(omega.td_error.abs(), mask).item(),
            "option_value_taken_mean": masked_mean(omega.a_tot, mask).item(),
            "option_target_mean": masked_mean(omega_targets, mask).item(),
        }
        if self.diagnosing:
            stats.update(option_diagnostics(out.option_q.detach(), executing, batch["options"][:, :-1], greedy_next,
                                            mask, pairs, args.kappa))
            if slope is not None:
                stats["diag_option_mixer_slope"] = slope
        return {"loss_omega": (args.beta_omega, omega.loss), "loss_lambda": (args.beta_lambda, loss_lambda)}, stats

    def modules(self) -> dict[str, torch.nn.Module]:
        """The networks a checkpoint holds, by name: QLearner's plus Psi and its target."""
        return {**super().modules(), "option_mixer": self.option_mixer, "target_option_mixer": self.target_option_mixer}
