"""What a controller that executes options (DIOMIX) or subtasks (LDSA) reports after a test phase."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from components.episode_buffer import EpisodeBatch
from controllers.option_analytics import action_names, batch_option_stats, write_action_names, write_trace


class OptionTestStats:
    """Controller mixin: option analytics of a test batch and its CSV traces, read from the field
    ``executing_option_field`` (the option that executes each step) of a controller with
    ``n_options`` options whose policy chooses from step ``first_policy_step`` on."""

    executing_option_field: str
    first_policy_step: int
    n_options: int

    def test_stats(self, batch: EpisodeBatch, env_info: dict[str, Any]) -> dict[str, float]:
        """``option_*`` statistics (controllers/option_analytics.py) of a test phase's episodes."""
        return batch_option_stats(batch, self.executing_option_field, self.n_options, env_info["n_actions"],
                                  self.first_policy_step)

    def write_test_trace(self, batch: EpisodeBatch, path: Path, n_episodes: int, env_info: dict[str, Any]) -> None:
        """The first ``n_episodes`` of a test phase as ``path`` (CSV), with ``action_names.json`` beside it."""
        write_trace(path, batch, self.executing_option_field, n_episodes)
        write_action_names(path.parent, action_names(env_info))
