"""Replays: play greedy test episodes of a checkpoint and write one GIF per episode.

    python src/tools/render_replay.py --config=ALG --env-config=ENV [--episodes N] [--out DIR]
        [--fps F] [--show-options] with checkpoint_path=results/models/<token> [load_step=..] [key=value ...]

The run is built as ``main.py`` builds it (same config merge and checks, no sacred run), the
checkpoint's networks are loaded (without ``checkpoint_path``: the untrained networks of the
seed), and ``runner.run(test_mode=True)`` plays N episodes with a per-step hook that takes the
frames. GIFs go to ``<local_results_path>/replays/<token>/<t_env>/episode_<k>.gif`` (``--out``
replaces the ``.../<t_env>`` directory); an untrained run's token is ``untrained_<name>_<env>``
and its t_env 0. Each GIF holds ``length + 1`` frames: the situation after the reset and after
each step. A caption band on top names episode, step and return so far; ``--show-options`` adds
the option each agent executes at that step (the controller's ``executing_option_field``).
Frames: SMAX by envs/smax/render.py, MPE by ``render(index)`` of envs/mpe/batch_env.py (PettingZoo's
``rgb_array`` picture plus agent numbers). See docs/replays.md.
"""
from __future__ import annotations

import argparse
import math
import runpy
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from components.episode_buffer import EpisodeBatch  # noqa: E402
from envs.multiagentenv import MultiAgentEnv  # noqa: E402
from preflight import check_checkpoints, check_components  # noqa: E402
from runs.builder import build_run  # noqa: E402
from runs.checkpoints import load_networks  # noqa: E402
from runs.names import env_label  # noqa: E402
from tools.plot_options import option_colours  # noqa: E402
from utils.checkpoint import CheckpointError  # noqa: E402
from utils.cli import parse_argv  # noqa: E402
from utils.config import ConfigError, build_config  # noqa: E402
from utils.logging import Logger, get_console_logger  # noqa: E402
from utils.seeding import seed_everything  # noqa: E402

AGENTS_PER_LINE = 4
LINE_PX = 18


@dataclass
class Replay:
    """One written GIF: ``length`` env steps, hence ``length + 1`` frames."""

    path: Path
    length: int


class FrameRecorder:
    """The ``on_step`` hook of ``EpisodeRunner.run``: keeps what every test env looks like at each t.

    SMAX envs (``get_state_snapshot``) are kept as world states and drawn after the episode, so
    that one view box frames the whole episode (a per-frame zoom would jump); other envs are
    drawn at once with ``render(index)``, for the envs still in their episode.
    """

    def __init__(self) -> None:
        self.env: MultiAgentEnv | None = None
        self.snapshots: list[Any] = []
        self.frames: dict[int, list[np.ndarray]] = defaultdict(list)

    def __call__(self, env: MultiAgentEnv, batch: EpisodeBatch, t: int) -> None:
        self.env = env
        if hasattr(env, "get_state_snapshot"):
            self.snapshots.append(env.get_state_snapshot())
            return
        filled = batch["filled"][:, t - 1, 0] if t > 0 else torch.ones(env.batch_size)
        for b in np.flatnonzero(filled.cpu().numpy()).tolist():
            self.frames[b].append(env.render(b))

    def episode_frames(self, index: int, length: int) -> list[np.ndarray]:
        """RGB frames ``[H, W, 3]`` uint8 of env ``index`` at t = 0 .. ``length``."""
        if not self.snapshots:
            return self.frames[index][: length + 1]
        from envs.smax.render import render_state, view_box

        world = self.env.world
        states = self.snapshots[: length + 1]
        view = view_box(world, states, index)
        return [render_state(world, state, index, view=view) for state in states]


def caption(frame: np.ndarray, title: str, options: list[int | None] | None, n_options: int) -> np.ndarray:
    """``frame [H, W, 3]`` uint8 under a white band ``[h, W, 3]`` holding ``title`` and, when
    ``options`` is given, ``agent i: ω<k>`` per agent in the option's colour (``—`` for None)."""
    lines = 1 + (0 if options is None else math.ceil(len(options) / AGENTS_PER_LINE))
    height, width = LINE_PX * lines + 6, frame.shape[1]
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    fig.text(0.01, 1 - (LINE_PX / 2 + 3) / height, title, fontsize=10, va="center", family="monospace")
    colours = option_colours(max(n_options, 1))
    for i, option in enumerate(options or []):
        row, col = divmod(i, AGENTS_PER_LINE)
        y = 1 - (LINE_PX * (row + 1.5) + 3) / height
        label = f"agent {i + 1}: " + ("—" if option is None else f"ω{option + 1}")
        colour = "grey" if option is None else colours[option % len(colours)]
        fig.text(0.01 + col / AGENTS_PER_LINE, y, label, fontsize=10, va="center", family="monospace",
                 color=colour, fontweight="bold")
    canvas.draw()
    band = np.asarray(canvas.buffer_rgba())[..., :3]
    return np.concatenate([band, frame], axis=0)


def captioned_frames(frames: list[np.ndarray], batch: EpisodeBatch, index: int, length: int,
                     option_field: str | None, n_options: int) -> list[np.ndarray]:
    """Caption frame t of env ``index`` with its step, the return of steps < t and, with an
    ``option_field``, each agent's option at t (none at t = ``length``: no action follows)."""
    rewards = batch["reward"][index, :length, 0].cpu().numpy()
    returns = np.concatenate([[0.0], np.cumsum(rewards)])
    options = batch[option_field][index, :length, :, 0].cpu().numpy() if option_field else None
    out = []
    # The step counter also keeps consecutive frames distinct: GIF writers (Pillow) merge identical
    # consecutive frames into one, which would break "frame t = situation t".
    for t, frame in enumerate(frames):
        shown = None
        if options is not None:
            shown = [None] * options.shape[1] if t == length else options[t].tolist()
        out.append(caption(frame, f"episode {index}  step {t}/{length}  return {returns[t]:.2f}", shown, n_options))
    return out


def replay_config(alg: str, env: str, overrides: list[str], episodes: int) -> dict[str, Any]:
    """The config of ``main.py`` for these names and overrides (checked the same way), set up to
    play ``episodes`` greedy test episodes."""
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    config = build_config(alg, env, overrides)
    check_components(config)
    if config["resume"]:
        raise ConfigError("render_replay loads networks only: give checkpoint_path=... instead of resume")
    config = check_checkpoints(config)
    # The training envs are never stepped and nothing is stored: keep both as small as allowed.
    return {**config, "test_nepisode": episodes, "batch_size_run": 1, "buffer_size": 1, "use_tensorboard": False}


def render_replays(config: dict[str, Any], out: Path | None = None, fps: float = 4.0,
                   show_options: bool = False) -> list[Replay]:
    """Play ``config["test_nepisode"]`` greedy episodes and write each one as a GIF; see the module
    docstring for where. Returns the replays in episode order."""
    import imageio.v2 as imageio

    console = get_console_logger()
    torch.set_num_threads(config["torch_threads"])
    seed_everything(config["seed"])
    job = build_run(config, Logger(console), token="replay")
    runner = job.runner
    try:
        if not callable(getattr(runner.test_env, "render", None)):
            raise ConfigError(f"env '{config['env']}' cannot draw frames (it has no render(index))")
        if config["checkpoint_path"]:
            path = load_networks(job, config["checkpoint_path"], config["load_step"])
            token, t_env = path.parent.name, int(path.name)
        else:
            console.info("no checkpoint_path: replaying untrained networks")
            token, t_env = f"untrained_{config['name']}_{env_label(config)}", 0
        out = Path(config["local_results_path"]) / "replays" / token / str(t_env) if out is None else Path(out)
        recorder = FrameRecorder()
        batch = runner.run(test_mode=True, on_step=recorder)
        option_field = runner.mac.executing_option_field if show_options else None
        if show_options and option_field is None:
            console.warning(f"--show-options: controller '{config['mac']}' has no options; frames show none")
        n_options = runner.mac.n_options
        lengths = batch["filled"][:, :, 0].sum(dim=1).long().tolist()
        out.mkdir(parents=True, exist_ok=True)
        replays = []
        for k, length in enumerate(lengths):
            frames = captioned_frames(recorder.episode_frames(k, length), batch, k, length, option_field, n_options)
            path = out / f"episode_{k}.gif"
            imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)  # duration in ms per frame
            replays.append(Replay(path, length))
        return replays
    finally:
        runner.close_env()


def main(argv: list[str]) -> int:
    before, with_part = (argv[: argv.index("with")], argv[argv.index("with"):]) if "with" in argv else (argv, [])
    parser = argparse.ArgumentParser(prog="render_replay.py", description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=1, help="greedy test episodes to replay (default 1)")
    parser.add_argument("--out", type=Path, default=None, help="directory of the GIFs (default results/replays/<token>/<t_env>)")
    parser.add_argument("--fps", type=float, default=4.0, help="GIF frames per second (default 4)")
    parser.add_argument("--show-options", action="store_true", help="caption each agent's executing option")
    flags, rest = parser.parse_known_args(before)
    if flags.fps <= 0:
        print(f"config error: --fps must be > 0, got {flags.fps}", file=sys.stderr)
        return 2
    try:
        alg, env, overrides = parse_argv(rest + with_part)
        config = replay_config(alg, env, overrides, flags.episodes)
        replays = render_replays(config, flags.out, flags.fps, flags.show_options)
    except (ConfigError, CheckpointError) as err:
        print(f"config error: {err}", file=sys.stderr)
        return 2
    for replay in replays:
        print(f"{replay.path} ({replay.length} steps, {replay.length + 1} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
