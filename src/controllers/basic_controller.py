"""BasicMAC: the multi-agent controller shared by VDN/QMIX (parameter-shared RNN agents)."""
from __future__ import annotations

from types import SimpleNamespace

import torch
import torch.nn as nn

from components.action_selectors import REGISTRY as selector_registry
from components.chunk_buffer import EPISODE_START
from components.episode_buffer import EpisodeBatch
from modules.agents import REGISTRY as agent_registry
from modules.agents.output import AgentOutput

# AgentOutput fields laid out per batch (``hidden`` stays in the agent's row layout)
PER_AGENT_FIELDS = ("q", "option_q", "logits", "selection")


class BasicMAC:
    """Builds agent inputs from an EpisodeBatch, holds the GRU hidden state, selects actions.

    Agent inputs per step: ``obs`` (+ previous action one-hot if ``obs_last_action``)
    (+ agent id one-hot if ``obs_agent_id``) -> ``[B, T, N, input_dim]``. One batched forward
    covers every env and agent. Over a whole row that holds several episodes (a batch with the
    ``episode_start`` field: the chunk replay unit) the hidden state and the previous action
    restart at every episode start.
    """

    # The agent kind it drives (an agent class's ``kind``; checked by learners/compatibility.py).
    kind = "actions"
    # Batch fields this controller writes beyond the runner's own (see components/scheme.py).
    extra_scheme: dict = {}
    # The batch field holding, per step, the option (DIOMIX) or subtask (LDSA) that executes the
    # action, read by the option analytics and replays; None for plain action controllers.
    executing_option_field: str | None = None
    # The first step of an episode whose executing option the policy chose (the analytics skip
    # the earlier ones): 0, except where the first option is drawn at random (DIOMIX).
    first_policy_step: int = 0
    n_options: int = 0

    def __init__(self, scheme: dict, groups: dict, args: SimpleNamespace):
        self.n_agents = args.n_agents
        self.n_actions = args.n_actions
        self.args = args
        self.input_shape = self._get_input_shape(scheme)
        self.agent = self._build_agent()
        self.action_selector = selector_registry[args.action_selector](
            args.epsilon_start, args.epsilon_finish, args.epsilon_anneal_time
        )
        self.hidden_states: torch.Tensor | None = None
        # torch draws of the policy (DIOMIX's first option, LDSA's Gumbel noise): the global RNG,
        # or a generator of its own where another thread trains at the same time (overlap_acting)
        self.torch_rng: torch.Generator | None = None
        # agent-id one-hots [1, N, 1, N], built once (expanded, never copied, per call)
        self.agent_ids = torch.eye(self.n_agents).view(1, self.n_agents, 1, self.n_agents)

    def _build_agent(self) -> nn.Module:
        return agent_registry[self.args.agent](
            self.input_shape, self.n_actions, self.args.rnn_hidden_dim, self.args.agent_init_scale,
            gru_impl=self.args.gru_impl,
        )

    def select_actions(self, ep_batch: EpisodeBatch, t_ep: int, t_env: int, test_mode: bool = False) -> torch.Tensor:
        """Actions ``[B, N]`` for step ``t_ep`` of every episode in ``ep_batch``."""
        q = self.forward(ep_batch, t_ep, test_mode).q
        avail = ep_batch["avail_actions"][:, t_ep]
        return self.action_selector.select(q, avail, t_env, test_mode)

    def forward(self, ep_batch: EpisodeBatch, t: int | None = None, test_mode: bool = False) -> AgentOutput:
        """The agent's output laid out per batch: ``q [B, N, A]`` (and the agent's other fields)
        at step ``t`` (hidden state carried), or ``[B, T, N, ...]`` over whole rows when ``t`` is
        None (hidden state from ``init_hidden``)."""
        flat, b, steps = self._build_inputs(ep_batch, t)
        out = self.agent(flat, self.hidden_states, starts=self._episode_starts(ep_batch, t), test_mode=test_mode,
                         generator=self.torch_rng)
        self.hidden_states = out.hidden

        def per_batch(x: torch.Tensor | None) -> torch.Tensor | None:
            if x is None:
                return None
            x = x.view(b, self.n_agents, steps, *x.shape[2:]).transpose(1, 2)
            return x[:, 0] if t is not None else x

        return out._replace(**{field: per_batch(getattr(out, field)) for field in PER_AGENT_FIELDS})

    def test_stats(self, batch: EpisodeBatch, env_info: dict) -> dict[str, float]:
        """Statistics of a test phase's episodes beyond the runner's (none for plain action values)."""
        return {}

    def write_test_trace(self, batch: EpisodeBatch, path, n_episodes: int, env_info: dict) -> None:
        """A trace file of a test phase's first episodes, for controllers that have one to write."""

    def init_hidden(self, batch_size: int) -> None:
        self.hidden_states = self.agent.init_hidden(batch_size * self.n_agents)

    def parameters(self):
        return self.agent.parameters()

    def to(self, device: torch.device) -> None:
        self.agent.to(device)
        self.agent_ids = self.agent_ids.to(device)

    def _episode_starts(self, batch: EpisodeBatch, t: int | None) -> torch.Tensor | None:
        """``[B * N, T]`` (the GRU's row layout) 1 where an episode starts inside a whole-row
        forward, or None: rollout steps (``t`` given) and batches without ``episode_start``."""
        if t is not None or EPISODE_START not in batch.data:
            return None
        starts = batch[EPISODE_START][:, :, 0]
        b, steps = starts.shape
        return starts[:, None].expand(b, self.n_agents, steps).reshape(b * self.n_agents, steps)

    def _build_inputs(self, batch: EpisodeBatch, t: int | None) -> tuple[torch.Tensor, int, int]:
        """Agent inputs ``[B * N, T, input_dim]`` (row b * N + i: agent i of episode b, the
        layout the GRU runs over) for step ``t`` (T = 1) or the whole sequence, and ``(B, T)``.

        Each part is laid out agent-major before the one concatenation, so no further copy is
        needed (on 27m_vs_30m one copy of a 32-episode batch's inputs is ~0.27 GiB)."""
        ts = slice(None) if t is None else slice(t, t + 1)
        obs = batch["obs"][:, ts].transpose(1, 2)
        b, n, steps = obs.shape[:3]
        parts = [obs]
        if self.args.obs_last_action:
            onehot = batch["actions_onehot"].transpose(1, 2)
            if t is None:
                last = torch.cat([torch.zeros_like(onehot[:, :, :1]), onehot[:, :, :-1]], dim=2)
                if EPISODE_START in batch.data:
                    last = last * (1 - batch[EPISODE_START][:, None, :, :].to(last.dtype))
                parts.append(last)
            elif t == 0:
                parts.append(torch.zeros_like(onehot[:, :, :1]))
            else:
                parts.append(onehot[:, :, t - 1 : t])
        if self.args.obs_agent_id:
            parts.append(self.agent_ids.expand(b, n, steps, n))
        return torch.cat(parts, dim=-1).view(b * n, steps, -1), b, steps

    def _get_input_shape(self, scheme: dict) -> int:
        shape = scheme["obs"]["vshape"][0]
        if self.args.obs_last_action:
            shape += self.n_actions
        if self.args.obs_agent_id:
            shape += self.n_agents
        return shape
