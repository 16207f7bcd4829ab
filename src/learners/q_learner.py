"""QLearner: 1-step double-Q TD learning of VDN / QMIX over padded episodes."""
from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import torch

from components.episode_buffer import EpisodeBatch
from learners.utils import build_optimizer, check_update, greedy_actions, masked_mean
from modules.mixers import REGISTRY as mixer_registry
from utils.checkpoint import load_state_dicts, save_state_dicts


class QLearner:
    """Trains a BasicMAC (and a mixer) on sampled episodes.

    For each transition t of a batch ``[B, T]``:
      q_tot_t = Mix(Q^i(h_t, u^i_t); s_t),
      y_t = r_t + gamma (1 - terminated_t) MixBar(QBar^i(hBar_{t+1}, u*^i_{t+1}); s_{t+1}),
      u* = argmax over available actions of the online Q (double Q) or of the target Q.
    Loss = masked mean of (q_tot - y)^2 over filled transitions; truncated episodes bootstrap.
    Hard target sync every ``target_update_interval`` gradient updates.

    Subclasses (DIOMIX, LDSA) override ``compute_losses``; ``train`` (guards, optimiser step,
    target sync, logging) and checkpointing are shared.
    """

    def __init__(self, mac, scheme: dict, logger, args: SimpleNamespace):
        self.args = args
        self.mac = mac
        self.logger = logger
        self.mixer = mixer_registry[args.mixer](args.n_agents, args.state_shape, args)
        self.target_mac = copy.deepcopy(mac)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.n_updates = 0
        self.log_stats_t = -args.learner_log_interval - 1
        self.build_optimiser()

    def build_optimiser(self) -> None:
        """One optimiser over every trained module (the non-target entries of ``modules``)."""
        self.params = [p for name, module in self.modules().items() if not name.startswith("target_")
                       for p in module.parameters()]
        self.optimiser = build_optimizer(self.params, self.args)

    def compute_losses(self, batch: EpisodeBatch) -> tuple[dict[str, torch.Tensor], dict[str, float]]:
        """Loss terms by name (the total under ``loss``) and the stats of ``batch``."""
        rewards = batch["reward"][:, :-1, 0]
        actions = batch["actions"][:, :-1]
        terminated = batch["terminated"][:, :-1, 0].float()
        mask = batch["filled"][:, :-1, 0].float()
        avail = batch["avail_actions"]

        self.mac.init_hidden(batch.batch_size)
        q_all = self.mac.forward(batch)
        chosen_q = torch.gather(q_all[:, :-1], dim=3, index=actions).squeeze(3)

        with torch.no_grad():
            self.target_mac.init_hidden(batch.batch_size)
            target_q_all = self.target_mac.forward(batch)[:, 1:]
            chooser = q_all.detach()[:, 1:] if self.args.double_q else target_q_all
            target_q = torch.gather(target_q_all, 3, greedy_actions(chooser, avail[:, 1:])).squeeze(3)
            target_q = self.target_mixer(target_q, batch["state"][:, 1:]).squeeze(-1)
            targets = rewards + self.args.gamma * (1 - terminated) * target_q

        q_tot = self.mixer(chosen_q, batch["state"][:, :-1]).squeeze(-1)
        td_error = q_tot - targets
        loss = masked_mean(td_error**2, mask)
        return {"loss": loss}, td_stats(td_error, q_tot, targets, mask)

    def train(self, batch: EpisodeBatch, t_env: int, episode_num: int) -> dict[str, float]:
        """One gradient update on ``batch``; returns the stats of this update."""
        terms, stats = self.compute_losses(batch)
        stats.update({name: value.item() for name, value in terms.items()})
        if not check_update(terms, stats["q_abs_max"], t_env, self.args):
            return stats
        self.optimiser.zero_grad()
        terms["loss"].backward()
        stats["grad_norm"] = torch.nn.utils.clip_grad_norm_(self.params, self.args.grad_norm_clip).item()
        self.optimiser.step()
        self.n_updates += 1
        if self.n_updates % self.args.target_update_interval == 0:
            self.update_targets()
        if t_env - self.log_stats_t >= self.args.learner_log_interval:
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


def td_stats(td_error: torch.Tensor, q_tot: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> dict[str, float]:
    """The TD stats every learner logs, from ``[B, T]`` tensors and their ``mask``."""
    return {
        "td_error_abs": masked_mean(td_error.abs(), mask).item(),
        "q_taken_mean": masked_mean(q_tot, mask).item(),
        "target_mean": masked_mean(targets, mask).item(),
        "q_abs_max": (q_tot.detach().abs() * mask).max().item(),
    }
