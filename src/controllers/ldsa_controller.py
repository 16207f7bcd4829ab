"""LDSAMAC: BasicMAC driving LDSAAgent, recording the chosen subtask of every agent and step."""
from __future__ import annotations

from types import SimpleNamespace

import torch
import torch.nn as nn

from components.episode_buffer import EpisodeBatch
from controllers.basic_controller import BasicMAC
from controllers.option_stats import OptionTestStats
from modules.agents import REGISTRY as agent_registry


class LDSAMAC(OptionTestStats, BasicMAC):
    """BasicMAC whose agents pick a subtask every step and act greedily (eps-greedy) on its head.

    ``select_actions`` writes ``options [B, T, N, 1]`` (long) at ``ts = t``: the subtask whose
    Q head chose the action at step t, in the same field and format as DIOMIX's options, so the
    option analytics read LDSA's subtask traces unchanged. Selection is a Gumbel sample in
    training rollouts and argmax in test mode. ``forward`` gives the agent's AgentOutput (q of
    the selected head, logits, selection) laid out per batch.
    """

    kind = "subtasks"
    extra_scheme: dict = {"options": {"vshape": (1,), "group": "agents", "dtype": torch.long}}
    # The field holding the subtask that executes the action at each step (read by the analytics).
    executing_option_field = "options"

    def __init__(self, scheme: dict, groups: dict, args: SimpleNamespace):
        # named as DIOMIX's option count, which the test-phase analytics read (OptionTestStats)
        self.n_options = args.n_subtasks
        super().__init__(scheme, groups, args)

    def _build_agent(self) -> nn.Module:
        return agent_registry[self.args.agent](
            self.input_shape, self.n_actions, self.args.rnn_hidden_dim, self.args.n_subtasks, self.args.subtask_dim
        )

    def select_actions(self, ep_batch: EpisodeBatch, t_ep: int, t_env: int, test_mode: bool = False) -> torch.Tensor:
        """Actions ``[B, N]`` for step ``t_ep``; writes the chosen subtasks to ``options`` at ``t_ep``."""
        out = self.forward(ep_batch, t_ep, test_mode)
        ep_batch.update({"options": out.selection.argmax(dim=-1)}, ts=t_ep)
        return self.action_selector.select(out.q, ep_batch["avail_actions"][:, t_ep], t_env, test_mode)
