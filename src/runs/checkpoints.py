"""A run's checkpoints: the whole run state (networks, targets, optimiser, replay buffer,
counters, RNG states) saved and restored, or the networks alone loaded; never non-finite ones."""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import torch

from runs.builder import ENV_SIZES, LoopState, Run
from utils.checkpoint import CheckpointError, find_checkpoint, load_state_dicts, save_state_dicts, write_checkpoint_dir
from utils.rng import global_rng_state, set_global_rng_state


class NonFiniteParametersError(FloatingPointError):
    """A network parameter became NaN or infinite: the run fails rather than save or report it."""


def check_finite_parameters(job: Run) -> None:
    """Raise NonFiniteParametersError naming the first non-finite network tensor (also when
    ``skip_nonfinite_updates`` kept every loss finite) and the last good checkpoint."""
    for name, module in job.learner.modules().items():
        for key, tensor in module.state_dict().items():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                raise NonFiniteParametersError(f"network tensor '{name}.{key}' is not finite at t_env "
                                               f"{job.runner.t_env}; {last_checkpoint_note(job)}")


def last_checkpoint_note(job: Run) -> str:
    """Where a failed run can restart from: its newest checkpoint, or that it has none."""
    try:
        return f"last good checkpoint: {find_checkpoint(job.models_dir)}"
    except CheckpointError:
        return "no checkpoint was saved before"


def save_run_checkpoint(job: Run) -> Path:
    """Write ``results/models/<token>/<t_env>/`` atomically: ``learner.pt`` (networks, targets,
    optimiser), ``state.pt`` (counters, replay buffer, RNG states) and ``config.json``; never
    for non-finite networks (NonFiniteParametersError)."""
    check_finite_parameters(job)

    def write(directory: Path) -> None:
        job.learner.save_models(directory)
        save_state_dicts({
            "t_env": job.runner.t_env,
            "runner": job.runner.state_dict(),
            "buffer": job.buffer.state_dict() if job.args.save_buffer else None,
            "loop": asdict(job.loop),
            "rng": global_rng_state(),
            "acting_rng": None if job.runner.mac.torch_rng is None else job.runner.mac.torch_rng.get_state(),
        }, directory / "state.pt")
        config = {k: v for k, v in vars(job.args).items() if k not in ENV_SIZES}
        (directory / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True))

    path = write_checkpoint_dir(job.models_dir, job.runner.t_env, write, job.args.keep_checkpoints)
    job.saved_at = job.runner.t_env
    job.logger.console.info(f"saved checkpoint {path}")
    return path


def load_run_checkpoint(job: Run, path: Path) -> None:
    """Restore everything ``save_run_checkpoint`` wrote; RNGs last, after every module exists."""
    job.learner.load_models(path)
    saved = load_state_dicts(path / "state.pt", {})
    job.runner.load_state_dict(saved["runner"])
    if saved["buffer"] is not None:
        job.buffer.load_state_dict(saved["buffer"])
    job.loop = LoopState(**saved["loop"])
    job.saved_at = job.runner.t_env
    set_global_rng_state(saved["rng"])
    if job.runner.mac.torch_rng is not None:
        job.runner.mac.torch_rng.set_state(saved["acting_rng"])


def load_networks(job: Run, checkpoint_path: str, load_step: int) -> Path:
    """Load a checkpoint's networks (not its run state) and set t_env to its step."""
    path = find_checkpoint(checkpoint_path, load_step)
    job.learner.load_models(path)
    job.runner.t_env = int(path.name)
    job.loop.last_save = job.runner.t_env
    job.logger.console.info(f"loaded checkpoint {path}")
    return path
