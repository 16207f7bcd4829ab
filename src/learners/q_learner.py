"""QLearner: 1-step double-Q TD learning of VDN / QMIX over padded episodes."""
from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import torch

from components.episode_buffer import EpisodeBatch
from learners.utils import build_optimizer, greedy_actions, masked_mean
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
    """

    def __init__(self, mac, scheme: dict, logger, args: SimpleNamespace):
        self.args = args
        self.mac = mac
        self.logger = logger
        self.mixer = mixer_registry[args.mixer](args.n_agents, args.state_shape, args)
        self.params = list(mac.parameters()) + list(self.mixer.parameters())
        self.optimiser = build_optimizer(self.params, args)
        self.target_mac = copy.deepcopy(mac)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.n_updates = 0
        self.log_stats_t = -args.learner_log_interval - 1

    def train(self, batch: EpisodeBatch, t_env: int, episode_num: int) -> dict[str, float]:
        """One gradient update on ``batch``; returns the stats of this update."""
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
            next_actions = greedy_actions(chooser, avail[:, 1:])
            target_q = torch.gather(target_q_all, 3, next_actions).squeeze(3)
            target_q = self.target_mixer(target_q, batch["state"][:, 1:]).squeeze(-1)
            targets = rewards + self.args.gamma * (1 - terminated) * target_q

        chosen_q = self.mixer(chosen_q, batch["state"][:, :-1]).squeeze(-1)
        td_error = chosen_q - targets
        loss = masked_mean(td_error**2, mask)

        self.optimiser.zero_grad()
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.params, self.args.grad_norm_clip)
        self.optimiser.step()
        self.n_updates += 1
        if self.n_updates % self.args.target_update_interval == 0:
            self.update_targets()

        stats = {
            "loss": loss.item(),
            "grad_norm": grad_norm.item(),
            "td_error_abs": masked_mean(td_error.abs(), mask).item(),
            "q_taken_mean": masked_mean(chosen_q, mask).item(),
            "target_mean": masked_mean(targets, mask).item(),
        }
        if t_env - self.log_stats_t >= self.args.learner_log_interval:
            for key, value in stats.items():
                self.logger.log_stat(key, value, t_env)
            self.log_stats_t = t_env
        return stats

    def update_targets(self) -> None:
        self.target_mac.load_state(self.mac)
        self.target_mixer.load_state_dict(self.mixer.state_dict())

    def to(self, device: torch.device) -> None:
        for module in (self.mac, self.target_mac, self.mixer, self.target_mixer):
            module.to(device)

    def modules(self) -> dict[str, torch.nn.Module]:
        """The networks a checkpoint holds, by name."""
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
        save_state_dicts(states, Path(path) / "learner.pt")

    def load_models(self, path: Path) -> None:
        states = load_state_dicts(Path(path) / "learner.pt", self.modules())
        self.optimiser.load_state_dict(states["optimiser"])
        self.n_updates = states["n_updates"]
