"""A run's checkpoints: the whole run state (networks, targets, optimiser, replay buffer,
counters, RNG states) saved and restored, or the networks alone loaded; never non-finite ones.

Each checkpoint records whether it is *good*, one a run can resume from and train on: every
network tensor within PARAMETER_BOUND, and its last gradient update neither non-finite
(skipped with ``skip_nonfinite_updates``) nor diverging (max |Q_tot| > ``q_divergence_bound``).
A failed run names its newest good checkpoint, and rotation (``keep_checkpoints``) keeps it. A
run whose updates ``skip_nonfinite_updates`` skips MAX_SKIPPED_IN_A_ROW times in a row fails
(``judge_update``): it no longer trains, so it may not end as a success.

A resumed run writes where its checkpoint is (``resumed_results_path``), under the lock of that
folder (``takes_run_lock``), and continues one lineage: the newer checkpoints of an older step it
resumes are moved aside (``supersede_newer_checkpoints``)."""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from runs.builder import ENV_SIZES, LoopState, Run
from runs.layout import MODELS, ResultsFolder
from sweeps.env import TOKEN_VAR
from utils.checkpoint import (CheckpointError, checkpoint_steps, complete_steps, find_checkpoint, load_state_dicts,
                              save_state_dicts, verify_file, write_checkpoint_dir)
from utils.logging import get_console_logger
from utils.rng import global_rng_state, set_global_rng_state

# The largest |value| of a network tensor in a good checkpoint. Networks start at O(1)
# (orthogonal init) and an Adam / RMSprop step moves a weight by about lr (RMSprop: at most
# lr / sqrt(1 - optim_alpha)), so at lr 1e-3 this is ~1e9 updates away from any sane run; and
# three layers of width 64 with weights of 1e6 make values of (64e6)^3 ~ 3e23, whose squared TD
# error overflows float32 (3.4e38): a network beyond it cannot train (an lr of 1e30 gets there in one step).
PARAMETER_BOUND = 1e6
# The verdict file of a checkpoint: {"good": bool, "problem": why not ("" when good)}.
HEALTH = "health.json"
# The folder of models/<token>/ that the newer checkpoints of a rewound run are moved into.
SUPERSEDED = "superseded"
# The gradient updates in a row that skip_nonfinite_updates may skip before the run fails. A skip
# changes no weight (nor the target networks), only the next batch is drawn anew, so a stretch this
# long means the networks, not a batch, make the loss non-finite (lr=1e30: every update after the
# first), and a run that goes on would report success for work it no longer does. A rare bad batch
# comes back 10 times in a row only with odds of (batch_size / filled rows)^10.
MAX_SKIPPED_IN_A_ROW = 10


class NonFiniteParametersError(FloatingPointError):
    """A network parameter became NaN or infinite: the run fails rather than save or report it."""


class SkippedUpdatesError(FloatingPointError):
    """``skip_nonfinite_updates`` skipped MAX_SKIPPED_IN_A_ROW updates in a row: the run no longer trains."""


def check_finite_parameters(job: Run) -> None:
    """Raise NonFiniteParametersError naming the first non-finite network tensor (also when
    ``skip_nonfinite_updates`` kept every loss finite) and the last good checkpoint."""
    for name, module in job.learner.modules().items():
        for key, tensor in module.state_dict().items():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                raise NonFiniteParametersError(f"network tensor '{name}.{key}' is not finite at t_env "
                                               f"{job.runner.t_env}; {last_checkpoint_note(job)}")


def last_checkpoint_note(job: Run) -> str:
    """Where a failed run can restart from: its newest good checkpoint, or that it has none."""
    good = last_good_checkpoint(job.models_dir)
    return f"last good checkpoint: {good}" if good else "no good checkpoint was saved before"


def skipped_term(stats: dict[str, float]) -> str:
    """The first non-finite loss term in the ``stats`` of an update (``learner.train``), which the
    learner then skipped (``skip_nonfinite_updates``; without it, it raised); "" for an update made."""
    return next((name for name, value in stats.items() if name.startswith("loss") and not math.isfinite(value)), "")


def judge_update(job: Run, stats: dict[str, float], t_env: int) -> None:
    """Record the verdict on the update that returned ``stats`` in the loop state (a checkpoint's
    health: ``update_problem``) and count the updates skipped in a row; raise SkippedUpdatesError,
    naming the key, the count and the last good checkpoint, once MAX_SKIPPED_IN_A_ROW are."""
    loop = job.loop
    loop.update_problem = update_problem(stats, t_env, job.args.q_divergence_bound)
    term = skipped_term(stats)
    loop.skipped_in_a_row = loop.skipped_in_a_row + 1 if term else 0
    if loop.skipped_in_a_row >= MAX_SKIPPED_IN_A_ROW:
        raise SkippedUpdatesError(
            f"skip_nonfinite_updates skipped {loop.skipped_in_a_row} gradient updates in a row (the limit, "
            f"MAX_SKIPPED_IN_A_ROW), the last at t_env {t_env} with loss term '{term}' not finite: the networks no "
            f"longer train; {last_checkpoint_note(job)}")


def update_problem(stats: dict[str, float], t_env: int, q_divergence_bound: float) -> str:
    """Why the gradient update that returned ``stats`` (``learner.train``) leaves no state to resume
    from, "" when it does not: a non-finite loss term (the update was skipped) or max |Q_tot|
    beyond ``q_divergence_bound`` (the learner only warns of it)."""
    term = skipped_term(stats)
    if term:
        return f"loss term '{term}' of the last update (t_env {t_env}) was not finite"
    if stats["q_abs_max"] > q_divergence_bound:
        return (f"the last update (t_env {t_env}) had max |Q_tot| {stats['q_abs_max']:.4g} > "
                f"q_divergence_bound {q_divergence_bound:.4g}")
    return ""


def state_problem(job: Run) -> str:
    """Why the run's current state would not be a good checkpoint, "" when it would: a network
    tensor beyond PARAMETER_BOUND, else the last update's problem (``loop.update_problem``)."""
    for name, module in job.learner.modules().items():
        for key, tensor in module.state_dict().items():
            if tensor.is_floating_point() and tensor.numel():
                peak = tensor.abs().max().item()
                if peak > PARAMETER_BOUND:
                    return (f"network tensor '{name}.{key}' reaches |value| {peak:.3g} > "
                            f"PARAMETER_BOUND {PARAMETER_BOUND:g}")
    return job.loop.update_problem


def checkpoint_problem(directory: Path) -> str:
    """The problem recorded in a complete checkpoint's HEALTH file ("" when good; checkpoints
    written before the file existed count as good, as they did then)."""
    path = Path(directory) / HEALTH
    if not path.is_file():
        return ""
    try:
        verify_file(path)
        return json.loads(path.read_text())["problem"]
    except (CheckpointError, OSError, ValueError, KeyError, TypeError) as err:
        return f"unreadable {path}: {err}"


def last_good_checkpoint(models_dir: Path) -> Path | None:
    """The newest complete checkpoint of a run directory that is good, or None."""
    if not Path(models_dir).is_dir():
        return None
    for step in reversed(complete_steps(models_dir)):
        directory = Path(models_dir).resolve() / str(step)
        if not checkpoint_problem(directory):
            return directory
    return None


def save_run_checkpoint(job: Run) -> Path:
    """Write ``results/models/<token>/<t_env>/`` atomically: ``learner.pt`` (networks, targets,
    optimiser), ``state.pt`` (counters, replay buffer, RNG states), ``config.json`` and the
    verdict HEALTH (state_problem; a checkpoint that is not good is logged as such); never for
    non-finite networks (NonFiniteParametersError). Rotation keeps the newest good checkpoint."""
    check_finite_parameters(job)
    problem = state_problem(job)
    last_good = last_good_checkpoint(job.models_dir) if problem else None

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
        (directory / HEALTH).write_text(json.dumps({"good": not problem, "problem": problem}))

    path = write_checkpoint_dir(job.models_dir, job.runner.t_env, write, job.args.keep_checkpoints,
                                also_keep=int(last_good.name) if last_good else None)
    job.saved_at = job.runner.t_env
    job.logger.console.info(f"saved checkpoint {path}")
    if problem:
        job.logger.console.warning(f"checkpoint {path} is not a good one to resume from: {problem}; "
                                   f"{last_checkpoint_note(job)}")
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
    """Load a checkpoint's networks and optimiser moments (not its run state) and set t_env to its
    step. The optimiser keeps this config's settings (lr, eps, weight decay, ...): a warm start,
    e.g. from the last good checkpoint of a run whose lr was too high, may change them."""
    path = find_checkpoint(checkpoint_path, load_step)
    settings = [{key: value for key, value in group.items() if key != "params"}
                for group in job.learner.optimiser.param_groups]
    job.learner.load_models(path)
    for group, own in zip(job.learner.optimiser.param_groups, settings):  # the loaded groups replace the old
        group.update(own)
    job.runner.t_env = int(path.name)
    job.loop.last_save = job.runner.t_env
    job.logger.console.info(f"loaded checkpoint {path}")
    return path


def takes_run_lock(config: dict[str, Any]) -> bool:
    """Whether the run holds the lock of its models/<token> folder: a training run that writes
    checkpoints (``save_model``), continues a run's (``resume``) or has a token a sweep fixed. The
    last also without ``save_model``: every try of a sweep's spec writes the same ``tb_logs/<token>``
    and records, so two at once would mix them."""
    return not config["evaluate"] and bool(config["save_model"] or config["resume"] or has_sweep_token())


def has_sweep_token() -> bool:
    """Whether a sweep fixed this run's token (sweeps/env.py). Only whether one is set: main.py
    checks that it is a valid folder name where it can refuse one (exit 2)."""
    return bool(os.environ.get(TOKEN_VAR))


def resumed_results_path(resume: str, checkpoint: Path, local_results_path: str) -> str:
    """The results folder of a run resumed from ``checkpoint`` (``find_checkpoint(resume)``): the
    one that holds it, ``<results>/models/<token>/<t_env>/``, so that its checkpoints, sacred
    record and TensorBoard files go beside the ones it continues, and a copied or moved results
    folder resumes in place, never touching the original. That is ``local_results_path`` (as given)
    when its models/<token> is the checkpoint's folder, also through a symlinked ``models/``; else
    the folder the path ``resume`` is in, with a warning naming both. Raises CheckpointError when
    neither ``resume`` nor the checkpoint lies in a ``<results>/models/<token>/`` folder."""
    folder = checkpoint.parent
    given = ResultsFolder(local_results_path).models_dir(folder.name)
    if given.is_dir() and os.path.samefile(given, folder):
        return local_results_path
    named = Path(os.path.abspath(resume))  # as written: a symlinked models/ keeps its results folder
    named_folder = named.parent if named.is_dir() and os.path.samefile(named, checkpoint) else named
    for candidate in (named_folder, folder):
        if candidate.parent.name == MODELS:
            results = candidate.parent.parent
            get_console_logger().warning(
                f"resume: {checkpoint} is in the results folder {results}, not under local_results_path "
                f"'{local_results_path}' ({given} is {'another folder' if given.exists() else 'missing'}): the run "
                f"resumes in place, writing its checkpoints, sacred record and TensorBoard files into {results}")
            return str(results)
    raise CheckpointError(f"resume: {checkpoint} is not in a <results>/models/<token>/<t_env>/ folder; a resumed run "
                          f"writes into the results folder that holds its checkpoint: move it to "
                          f"<results>/models/{folder.name}/{checkpoint.name}/ and resume it from there")


def supersede_newer_checkpoints(job: Run, step: int) -> None:
    """Move the checkpoints of ``job`` newer than ``step``, the one it resumes, into
    ``models/<token>/superseded/<n>_after_<step>/`` (a warning names them): the run continues from
    ``step``, so they are no longer its latest (a later resume of the token would continue them,
    not this run) and rotation neither counts them nor deletes the one resumed from for them."""
    newer = [s for s in checkpoint_steps(job.models_dir) if s > step]
    if not newer:
        return
    superseded = job.models_dir / SUPERSEDED
    numbers = [p.name.split("_")[0] for p in superseded.iterdir()] if superseded.is_dir() else []
    earlier = [int(n) for n in numbers if n.isdigit()]
    target = superseded / f"{max(earlier, default=0) + 1}_after_{step}"
    target.mkdir(parents=True)
    for newer_step in newer:
        os.replace(job.models_dir / str(newer_step), target / str(newer_step))
    job.logger.console.warning(f"resumed from step {step} of {job.models_dir}: its newer checkpoints "
                               f"{', '.join(map(str, newer))} are superseded: moved to {target}")
