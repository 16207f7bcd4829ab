"""OptionMAC: call-and-return option execution for DIOMIX agents (paper section 4.1, Algorithm 1)."""
from __future__ import annotations

from types import SimpleNamespace

import torch
import torch.nn as nn

from components.action_selectors import EpsilonGreedyActionSelector
from components.episode_buffer import EpisodeBatch
from controllers.basic_controller import BasicMAC
from controllers.option_stats import OptionTestStats
from modules.agents import REGISTRY as agent_registry


def _or_default(value: float | None, default: float) -> float:
    """Option epsilon keys are null when they follow the action epsilon keys."""
    return default if value is None else value


class OptionMAC(OptionTestStats, BasicMAC):
    """BasicMAC whose agents choose an option every step and act under the previous one.

    Index convention (docs/diomix.md): at step t agent i acts with the option chosen at t-1,
    ``u_t ~ eps-greedy Q(h_t, o_{t-1}, .)`` over available actions, then chooses
    ``o_t ~ eps-greedy Q_Omega(h_t, .)`` for step t+1. ``o_{-1}`` is uniform at random
    (Algorithm 1 line 2). Re-choosing the running option continues it, so Q_Omega acts as the
    termination condition. Test mode is greedy in both choices (the random o_{-1} stays).

    Batch fields written at ``ts = t`` (``[B, T, N, 1]`` long):
      ``prev_options``: o_{t-1}, the option executing the action u_t,
      ``options``: o_t, the option chosen at t for step t+1.
    """

    kind = "options"
    extra_scheme: dict = {
        "options": {"vshape": (1,), "group": "agents", "dtype": torch.long},
        "prev_options": {"vshape": (1,), "group": "agents", "dtype": torch.long},
    }
    # The field holding the option that executes the action at each step (read by the analytics).
    executing_option_field = "prev_options"
    # o_{-1}, which executes step 0, is random, not chosen by the policy
    first_policy_step = 1

    def __init__(self, scheme: dict, groups: dict, args: SimpleNamespace):
        self.n_options = args.n_options
        super().__init__(scheme, groups, args)
        self.option_selector = EpsilonGreedyActionSelector(
            _or_default(args.option_epsilon_start, args.epsilon_start),
            _or_default(args.option_epsilon_finish, args.epsilon_finish),
            int(_or_default(args.option_epsilon_anneal_time, args.epsilon_anneal_time)),
        )

    def _build_agent(self) -> nn.Module:
        return agent_registry[self.args.agent](
            self.input_shape, self.n_actions, self.args.rnn_hidden_dim, self.args.agent_init_scale, self.n_options,
            self.args.option_trunk_grad, gru_impl=self.args.gru_impl,
        )

    def select_actions(self, ep_batch: EpisodeBatch, t_ep: int, t_env: int, test_mode: bool = False) -> torch.Tensor:
        """Actions ``[B, N]`` for step ``t_ep``; writes ``prev_options`` and ``options`` at ``t_ep``."""
        out = self.forward(ep_batch, t_ep, test_mode)
        q_actions, q_options = out.q, out.option_q
        b = q_actions.shape[0]
        if t_ep == 0:
            prev = torch.randint(self.n_options, (b, self.n_agents), device=q_actions.device, generator=self.torch_rng)
        else:
            prev = ep_batch["options"][:, t_ep - 1, :, 0]
        q_running = torch.gather(q_actions, 2, prev[..., None, None].expand(-1, -1, 1, self.n_actions)).squeeze(2)
        actions = self.action_selector.select(q_running, ep_batch["avail_actions"][:, t_ep], t_env, test_mode)
        options = self.option_selector.select(q_options, None, t_env, test_mode)
        ep_batch.update({"prev_options": prev, "options": options}, ts=t_ep)
        return actions
