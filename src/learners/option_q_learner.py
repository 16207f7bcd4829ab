"""OptionQLearner: DIOMIX's joint update of the agents, Phi (action mixer) and Psi (option mixer)."""
from __future__ import annotations

import copy
from types import SimpleNamespace

import torch
import torch.nn.functional as F

from components.episode_buffer import EpisodeBatch
from learners.option_losses import individual_option_advantage, option_kl_loss_eq5
from learners.q_learner import QLearner, Term
from learners.utils import masked_mean, one_step_targets, squared_td_loss
from modules.agents.output import AgentOutput
from modules.mixers import REGISTRY as mixer_registry
from modules.mixers.input import MixerInput

OPTION_VALUE_LOSSES = ("advantage", "q")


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
                        ``option_value_loss=q`` mixes Q_Omega^i instead of A^i (figure 7).
      L_lambda (eq. 5): sum_i KL(softmax(Q_Omega^i(h_t)/kappa) || softmax(Q_Omega^i(h_{t+1})/kappa))
                        over pairs of consecutive transitions of one episode.
    Both TD terms read the same pairing, so omega_{t+1} always exists: it is stored at every
    transition, the last one of a truncated episode included. Episodes may start mid-row (the
    chunk unit): slot t+1 is then still t's own next slot, since each episode's final slot
    (``filled = 0``) follows its last transition.
    """

    controller_kinds = ("options",)

    @classmethod
    def check_config(cls, config: dict) -> None:
        """``option_value_loss`` and ``option_mixer`` must name what exists."""
        if config["option_value_loss"] not in OPTION_VALUE_LOSSES:
            raise ValueError(f"config key 'option_value_loss': unknown value '{config['option_value_loss']}' "
                             f"(valid: {', '.join(OPTION_VALUE_LOSSES)})")
        option_mixer_name(SimpleNamespace(**config))

    def __init__(self, mac, scheme: dict, logger, args: SimpleNamespace):
        self.check_config(vars(args))
        # Psi exists before QLearner builds the optimiser over ``modules()``.
        self.option_mixer = mixer_registry[option_mixer_name(args)](args.n_agents, args.state_shape, args)
        self.target_option_mixer = copy.deepcopy(self.option_mixer)
        super().__init__(mac, scheme, logger, args)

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

    def extra_terms(self, batch: EpisodeBatch, out: AgentOutput, target_out: AgentOutput,
                    mask: torch.Tensor) -> tuple[dict[str, Term], dict[str, float]]:
        """L_Omega (eq. 3) and L_lambda (eqs. 4-5), weighted by beta_omega and beta_lambda."""
        args = self.args
        executing, next_options = batch["prev_options"][:, :-1], batch["options"][:, :-1]
        filled = batch["filled"][..., 0].float()
        n_options = out.option_q.shape[-1]

        # eq. 3 on Algorithm 1's tuple: r_t was earned under omega_t, tau' continues under omega_{t+1}
        values = self._option_values(out.option_q[:, :-1])
        chosen_a = torch.gather(values, 3, executing).squeeze(3)
        a_tot = self.option_mixer(MixerInput(chosen_a, batch["state"][:, :-1], F.one_hot(executing[..., 0], n_options),
                                             values.max(dim=-1).values)).squeeze(-1)
        with torch.no_grad():
            next_values = self._option_values(target_out.option_q[:, 1:])
            next_a = torch.gather(next_values, 3, next_options).squeeze(3)
            next_tot = self.target_option_mixer(MixerInput(next_a, batch["state"][:, 1:],
                                                           F.one_hot(next_options[..., 0], n_options),
                                                           next_values.max(dim=-1).values)).squeeze(-1)
            omega_targets = one_step_targets(batch["reward"][:, :-1, 0], batch["terminated"][:, :-1, 0].float(),
                                             next_tot, args.gamma)
        loss_omega, omega_error = squared_td_loss(a_tot, omega_targets, mask)

        # eqs. 4-5: never across an episode end or into padding
        loss_lambda = option_kl_loss_eq5(out.option_q, filled[:, :-1] * filled[:, 1:], args.kappa)

        stats = {
            "option_td_error_abs": masked_mean(omega_error.abs(), mask).item(),
            "option_value_taken_mean": masked_mean(a_tot, mask).item(),
            "option_target_mean": masked_mean(omega_targets, mask).item(),
        }
        return {"loss_omega": (args.beta_omega, loss_omega), "loss_lambda": (args.beta_lambda, loss_lambda)}, stats

    def modules(self) -> dict[str, torch.nn.Module]:
        """The networks a checkpoint holds, by name: QLearner's plus Psi and its target."""
        return {**super().modules(), "option_mixer": self.option_mixer, "target_option_mixer": self.target_option_mixer}
