"""QLearner: 1-step double-Q TD learning of VDN / QMIX, with the seams other value-based learners plug into."""
from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import torch
import torch.nn.functional as F

from components.episode_buffer import EpisodeBatch
from learners.grad_diagnostics import mixer_slope, term_gradient_stats
from learners.utils import (Term, build_optimiser, check_update, greedy_actions, masked_mean, one_step_targets,
                            squared_td_loss)
from modules.agents.output import AgentOutput
from modules.mixers import REGISTRY as mixer_registry
from modules.mixers.input import MixerInput
from utils.checkpoint import load_state_dicts, save_state_dicts


class QLearner:
    """Trains a controller's agent (and a mixer) on sampled rows (episodes or chunks).

    For each transition t of a batch ``[B, T+1]`` (T transitions, and the slot after each):
      q_tot_t = Mix(Q^i(h_t, u^i_t); s_t),
      y_t = r_t + gamma (1 - terminated_t) MixBar(QBar^i(hBar_{t+1}, u*^i_{t+1}); s_{t+1}),
      u* = argmax over available actions of the online Q (double Q) or of the target Q.
    L_TD = masked mean of (q_tot - y)^2 over filled transitions; truncated episodes bootstrap.
    Hard target sync every ``target_update_interval`` gradient updates.

    The seams a subclass overrides (DIOMIX, LDSA): ``chosen_action_values`` and
    ``next_action_values`` (which action values the TD term reads at t and at t+1) and
    ``extra_terms`` (more weighted loss terms and stats from the same forward passes);
    ``train`` (guards, optimiser step, target sync, logging) and checkpointing are shared.
    With ``log_diagnostics`` every log step also logs how each term moves each of
    ``gradient_groups`` (``learners/grad_diagnostics.py``), and ``self.diagnosing`` tells
    ``extra_terms`` to add its own ``diag_*`` stats.
    """

    # The controller kinds whose output this learner reads (learners/compatibility.py).
    controller_kinds: tuple[str, ...] = ("actions",)

    def __init__(self, mac, logger, args: SimpleNamespace):
        self.args = args
        self.mac = mac
        self.logger = logger
        self.mixer = mixer_registry[args.mixer](args.n_agents, args.state_shape, args)
        self.target_mac = copy.deepcopy(mac)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.n_updates = 0
        self.diagnosing = False
        self.log_stats_t = -args.learner_log_interval - 1
        self.init_optimiser()

    @classmethod
    def check_config(cls, config: dict) -> None:
        """Raise ValueError naming the key of a value this learner cannot use (run before anything is built)."""

    def init_optimiser(self) -> None:
        """One optimiser over every trained module (the non-target entries of ``modules``)."""
        self.params = [p for name, module in self.modules().items() if not name.startswith("target_")
                       for p in module.parameters()]
        self.optimiser = build_optimiser(self.params, self.args)

    def chosen_action_values(self, batch: EpisodeBatch, out: AgentOutput) -> torch.Tensor:
        """The values over actions ``[B, T, N, A]`` under which the action of each transition t was taken."""
        return out.q[:, :-1]

    def next_action_values(self, batch: EpisodeBatch, q: torch.Tensor) -> torch.Tensor:
        """The values over actions ``[B, T, N, A]`` at t+1 that bootstrap transition t, from the
        ``q`` field of an online or target AgentOutput."""
        return q[:, 1:]

    def extra_terms(self, batch: EpisodeBatch, out: AgentOutput, target_out: AgentOutput,
                    mask: torch.Tensor) -> tuple[dict[str, Term], dict[str, float]]:
        """More loss terms by name (weight, value) and their stats; ``mask [B, T]`` marks the transitions."""
        return {}, {}

    def gradient_groups(self) -> dict[str, list[torch.nn.Parameter]]:
        """The trained parameters by group, for the diagnostics: the agent's ``parameter_groups``
        (trunk, heads), then each other trained module of ``modules`` by its name (mixers)."""
        groups = {name: [p for module in modules for p in module.parameters()]
                  for name, modules in self.mac.agent.parameter_groups().items()}
        for name, module in self.modules().items():
            if name != "agent" and not name.startswith("target_"):
                groups[name] = list(module.parameters())
        return groups

    def compute_losses(self, batch: EpisodeBatch) -> tuple[dict[str, torch.Tensor], dict[str, float]]:
        """Loss terms by name (the total under ``loss``, the TD term under ``loss_td``) and the stats of ``batch``."""
        weighted, stats = self.weighted_terms(batch)
        return with_total(weighted), stats

    def weighted_terms(self, batch: EpisodeBatch) -> tuple[dict[str, Term], dict[str, float]]:
        """Every term of the loss by name with its weight: ``loss_td`` (weight 1), then ``extra_terms``'."""
        rewards = batch["reward"][:, :-1, 0]
        terminated = batch["terminated"][:, :-1, 0].float()
        mask = batch["filled"][:, :-1, 0].float()
        avail = batch["avail_actions"]

        self.mac.init_hidden(batch.batch_size)
        out = self.mac.forward(batch)
        with torch.no_grad():
            self.target_mac.init_hidden(batch.batch_size)
            target_out = self.target_mac.forward(batch)

        q_now = self.chosen_action_values(batch, out)
        actions = batch["actions"][:, :-1]
        chosen_q = torch.gather(q_now, dim=3, index=actions).squeeze(3)
        q_tot = self.mixer(self.mixer_input(q_now, chosen_q, batch["actions_onehot"][:, :-1], avail[:, :-1],
                                            batch["state"][:, :-1])).squeeze(-1)
        with torch.no_grad():
            target_next = self.next_action_values(batch, target_out.q)
            chooser = self.next_action_values(batch, out.q.detach()) if self.args.double_q else target_next
            best = greedy_actions(chooser, avail[:, 1:])
            next_q = torch.gather(target_next, 3, best).squeeze(3)
            next_tot = self.target_mixer(self.mixer_input(target_next, next_q, F.one_hot(best[..., 0], q_now.shape[-1]),
                                                          avail[:, 1:], batch["state"][:, 1:])).squeeze(-1)
            targets = one_step_targets(rewards, terminated, next_tot, self.args.gamma)
        loss_td, td_error = squared_td_loss(q_tot, targets, mask)

        extra, extra_stats = self.extra_terms(batch, out, target_out, mask)
        stats = td_stats(td_error, q_tot, targets, mask)
        stats.update(extra_stats)
        if self.diagnosing and chosen_q.requires_grad:
            stats["diag_mixer_slope"] = mixer_slope(q_tot, chosen_q, mask)
        return {"loss_td": (1.0, loss_td), **extra}, stats

    @staticmethod
    def mixer_input(q: torch.Tensor, chosen: torch.Tensor, choices: torch.Tensor, avail: torch.Tensor,
                    states: torch.Tensor) -> MixerInput:
        """A MixerInput from the values over actions ``q [B, T, N, A]``, the chosen ones ``[B, T, N]``,
        their one-hots and the available actions (for the greedy values)."""
        max_qs = q.masked_fill(avail == 0, -torch.inf).max(dim=-1).values
        return MixerInput(chosen, states, choices, torch.where((avail > 0).any(dim=-1), max_qs, 0.0))

    def train(self, batch: EpisodeBatch, t_env: int) -> dict[str, float]:
        """One gradient update on ``batch``, logged at env step ``t_env``; returns the stats of this update."""
        logging_now = t_env - self.log_stats_t >= self.args.learner_log_interval
        self.diagnosing = logging_now and self.args.log_diagnostics
        weighted, stats = self.weighted_terms(batch)
        terms = with_total(weighted)
        stats.update({name: value.item() for name, value in terms.items()})
        if not check_update(terms, stats["q_abs_max"], t_env, self.args):
            return stats
        if self.diagnosing:
            stats.update({f"diag_{name}": value for name, value in stats.items() if name.startswith("loss")})
            stats.update(term_gradient_stats(weighted, self.gradient_groups(), self.args.grad_norm_clip, self.optimiser))
        self.optimiser.zero_grad()
        terms["loss"].backward()
        stats["grad_norm"] = torch.nn.utils.clip_grad_norm_(self.params, self.args.grad_norm_clip).item()
        self.optimiser.step()
        self.n_updates += 1
        if self.n_updates % self.args.target_update_interval == 0:
            self.update_targets()
        if logging_now:
            for key, value in stats.items():
                self.logger.log_stat(key, value, t_env)
            self.log_stats_t = t_env
        return stats

    def update_targets(self) -> None:
        """Hard sync: every ``target_<name>`` module takes the weights of ``<name>``."""
        named = self.modules()
        for name, module in named.items():
            if name.startswith("target_"):
                module.load_state_dict(named[name[len("target_"):]].state_dict())

    def to(self, device: torch.device) -> None:
        for module in self.modules().values():
            module.to(device)

    def modules(self) -> dict[str, torch.nn.Module]:
        """The networks a checkpoint holds, by name; ``target_X`` is the target copy of ``X``."""
        return {
            "agent": self.mac.agent,
            "target_agent": self.target_mac.agent,
            "mixer": self.mixer,
            "target_mixer": self.target_mixer,
        }

    def save_models(self, path: Path) -> None:
        states = {name: module.state_dict() for name, module in self.modules().items()}
        states["optimiser"] = self.optimiser.state_dict()
        states["n_updates"] = self.n_updates
        states["log_stats_t"] = self.log_stats_t
        save_state_dicts(states, Path(path) / "learner.pt")

    def load_models(self, path: Path) -> None:
        states = load_state_dicts(Path(path) / "learner.pt", self.modules())
        self.optimiser.load_state_dict(states["optimiser"])
        self.n_updates = states["n_updates"]
        self.log_stats_t = states["log_stats_t"]


def with_total(weighted: dict[str, Term]) -> dict[str, torch.Tensor]:
    """The terms' values by name, led by their weighted sum under ``loss``."""
    loss = sum(weight * value for weight, value in weighted.values())
    return {"loss": loss, **{name: value for name, (_, value) in weighted.items()}}


def td_stats(td_error: torch.Tensor, q_tot: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> dict[str, float]:
    """The TD stats every learner logs, from ``[B, T]`` tensors and their ``mask``."""
    return {
        "td_error_abs": masked_mean(td_error.abs(), mask).item(),
        "q_taken_mean": masked_mean(q_tot, mask).item(),
        "target_mean": masked_mean(targets, mask).item(),
        "q_abs_max": (q_tot.detach().abs() * mask).max().item(),
    }
