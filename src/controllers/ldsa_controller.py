"""LDSAMAC: BasicMAC driving LDSAAgent, recording the chosen subtask of every agent and step."""
from __future__ import annotations

from types import SimpleNamespace

import torch
import torch.nn as nn

from components.episode_buffer import EpisodeBatch
from controllers.basic_controller import BasicMAC
from modules.agents import REGISTRY as agent_registry
from modules.agents.ldsa_agent import LDSAOutput


class LDSAMAC(BasicMAC):
    """BasicMAC whose agents pick a subtask every step and act greedily (eps-greedy) on its head.

    ``select_actions`` writes ``options [B, T, N, 1]`` (long) at ``ts = t``: the subtask whose
    Q head chose the action at step t, in the same field and format as DIOMIX's options, so the
    option analytics read LDSA's subtask traces unchanged. Selection is a Gumbel sample in
    training rollouts and argmax in test mode.
    """

    extra_scheme: dict = {"options": {"vshape": (1,), "group": "agents", "dtype": torch.long}}
    # The field holding the subtask that executes the action at each step (read by the analytics).
    executing_option_field = "options"

    def __init__(self, scheme: dict, groups: dict, args: SimpleNamespace):
        # named as DIOMIX's option count, which the test-phase analytics read (run.run_test)
        self.n_options = args.n_subtasks
        super().__init__(scheme, groups, args)
        # the latest forward pass, kept like the hidden state: the learner's regularisers read the
        # logits of the very pass its TD loss went through
        self.last_output: LDSAOutput | None = None

    def _build_agent(self) -> nn.Module:
        return agent_registry[self.args.agent](
            self.input_shape, self.n_actions, self.args.rnn_hidden_dim, self.args.n_subtasks, self.args.subtask_dim
        )

    def select_actions(self, ep_batch: EpisodeBatch, t_ep: int, t_env: int, test_mode: bool = False) -> torch.Tensor:
        """Actions ``[B, N]`` for step ``t_ep``; writes the chosen subtasks to ``options`` at ``t_ep``."""
        out = self.forward_subtasks(ep_batch, t_ep, test_mode)
        ep_batch.update({"options": out.selection.argmax(dim=-1)}, ts=t_ep)
        return self.action_selector.select(out.q, ep_batch["avail_actions"][:, t_ep], t_env, test_mode)

    def forward(self, ep_batch: EpisodeBatch, t: int | None = None, test_mode: bool = False) -> torch.Tensor:
        """Q-values of the selected subtask: ``[B, N, A]`` at step ``t``, else ``[B, T, N, A]``."""
        return self.forward_subtasks(ep_batch, t, test_mode).q

    def forward_subtasks(self, ep_batch: EpisodeBatch, t: int | None = None, test_mode: bool = False) -> LDSAOutput:
        """LDSAOutput with fields laid out per batch: ``q [B, (T,) N, A]``, ``logits`` and
        ``selection [B, (T,) N, K]`` (no T axis when ``t`` is given), and the carried
        ``hidden [1, B*N, 2H]``; also kept as ``last_output``."""
        flat, b, steps = self._build_inputs(ep_batch, t)
        out = self.agent(flat, self.hidden_states, test_mode, starts=self._episode_starts(ep_batch, t))
        self.hidden_states = out.hidden

        def per_batch(x: torch.Tensor) -> torch.Tensor:
            x = x.view(b, self.n_agents, steps, -1).transpose(1, 2)
            return x[:, 0] if t is not None else x

        self.last_output = LDSAOutput(per_batch(out.q), per_batch(out.logits), per_batch(out.selection), out.hidden)
        return self.last_output
