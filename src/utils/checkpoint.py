"""Checkpoint files: atomic, checksummed writes and safe loads that name what is wrong.

A checkpoint directory ``<models>/<t_env>/`` is *complete* when it holds ``checksums.sha256``
(``sha256sum`` format, written last) and every file that manifest lists. Loads verify a file
against the manifest before unpickling it, and unpickle with ``weights_only=True``: tensors and
plain containers only, so a tampered checkpoint cannot run code.
"""
from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import pickle
import shutil
from pathlib import Path
from typing import Any, Callable

import torch

MANIFEST = "checksums.sha256"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable, tampered with, or does not fit the model."""


class CheckpointWriteError(CheckpointError):
    """A checkpoint that could not be written (disk full, read-only folder); nothing partial is left."""


def save_state_dicts(states: dict[str, Any], path: Path) -> None:
    """``torch.save`` to a temporary file in the same directory, then rename over ``path``, so a
    kill during the write never leaves a half-written file under the final name. Writing through
    our own file object makes a full disk an OSError with its errno (ENOSPC), not a bare
    RuntimeError from torch's C++ writer."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(states, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def file_sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def read_manifest(directory: Path) -> dict[str, str] | None:
    """``{file name: sha256}`` of a checkpoint directory, or None when it has no manifest."""
    manifest = Path(directory) / MANIFEST
    if not manifest.is_file():
        return None
    sums = {}
    try:
        for line in manifest.read_text().splitlines():
            digest, _, name = line.partition("  ")
            sums[name] = digest
    except (OSError, UnicodeDecodeError) as err:
        raise CheckpointError(f"cannot read {manifest}: {err}") from err
    return sums


def write_manifest(directory: Path) -> None:
    """Hash every file of ``directory`` into its manifest (fsynced: it marks the checkpoint complete)."""
    directory = Path(directory)
    lines = [f"{file_sha256(p)}  {p.name}" for p in sorted(directory.iterdir()) if p.is_file() and p.name != MANIFEST]
    with open(directory / MANIFEST, "w") as f:
        f.write("\n".join(lines) + "\n")
        f.flush()
        os.fsync(f.fileno())


def verify_file(path: Path) -> None:
    """Check ``path`` against the manifest of its directory (where there is one)."""
    path = Path(path)
    sums = read_manifest(path.parent)
    if sums is None:
        return
    if path.name not in sums:
        raise CheckpointError(f"checkpoint file {path} is not listed in {path.parent / MANIFEST}")
    try:
        digest = file_sha256(path)
    except OSError as err:  # gone or unreadable since the manifest was read (a live writer's rotation)
        raise CheckpointError(f"cannot read checkpoint file {path}: {err.strerror or err}") from err
    if digest != sums[path.name]:
        raise CheckpointError(f"checkpoint file {path} is corrupt: its sha256 differs from {path.parent / MANIFEST}")


def load_state_dicts(path: Path, modules: dict[str, torch.nn.Module], mmap: bool = False) -> dict[str, Any]:
    """Load ``path`` and copy its state dicts into ``modules`` (by name); return all entries.
    ``mmap`` maps the tensors' storage instead of reading it (a check that the file unpickles
    safely costs no memory then, however large its replay buffer).

    Raises CheckpointError naming the path for a missing, corrupt (checksum), unreadable or
    unsafe (pickled objects beyond tensors and plain types) file, and naming the module and
    tensor for a missing entry or a shape mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint file not found: {path}")
    verify_file(path)
    try:
        states = torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as err:
        raise CheckpointError(f"refused checkpoint {path}: it holds pickled objects other than tensors and plain "
                              f"types, which could run code; it was not loaded ({str(err).splitlines()[0]})") from None
    except Exception as err:
        raise CheckpointError(f"cannot read checkpoint {path}: {type(err).__name__}: {err}") from err
    if not isinstance(states, dict):
        raise CheckpointError(f"checkpoint {path} does not hold a dict of states")
    for name, module in modules.items():
        load_module(path, states, name, module)
    return states


def load_module(path: Path, states: dict[str, Any], name: str, module: torch.nn.Module) -> None:
    """Copy ``states[name]`` into ``module`` after checking its tensor names and shapes."""
    if name not in states:
        raise CheckpointError(f"checkpoint {path} has no '{name}' (it holds {sorted(states)})")
    own = module.state_dict()
    saved = states[name]
    missing = sorted(set(own) - set(saved))
    unexpected = sorted(set(saved) - set(own))
    if missing or unexpected:
        raise CheckpointError(
            f"checkpoint {path}: '{name}' does not match the model (missing {missing}, unexpected {unexpected})"
        )
    for key, tensor in own.items():
        if saved[key].shape != tensor.shape:
            raise CheckpointError(
                f"checkpoint {path}: tensor '{name}.{key}' has shape {tuple(saved[key].shape)}, "
                f"the model expects {tuple(tensor.shape)}"
            )
    module.load_state_dict(saved)


def incomplete_reason(directory: Path) -> str:
    """Why ``directory`` is not a complete checkpoint ("" when it is one)."""
    sums = read_manifest(directory)
    if sums is None:
        return f"no {MANIFEST} (a save that did not finish, or one written before checksums)"
    missing = sorted(name for name in sums if not (Path(directory) / name).is_file())
    if "learner.pt" not in sums:
        missing = ["learner.pt", *missing]
    return f"{', '.join(missing)} missing" if missing else ""


def find_checkpoint(path: str | Path, load_step: int = 0) -> Path:
    """Resolve ``path`` to one complete ``<t_env>`` checkpoint directory (an absolute path).

    ``path`` is either a checkpoint directory itself (it holds checkpoint files) or a run's
    ``results/models/<token>`` directory, in which case the newest *complete* checkpoint is
    taken for ``load_step`` 0, else the complete one closest to ``load_step``. Partial writes
    (``.<t>.tmp``, or a step directory without its manifest or a listed file) are never picked.
    """
    root = Path(path).resolve()
    if not root.is_dir():
        raise CheckpointError(f"checkpoint path does not exist or is not a directory: {path}")
    if any((root / name).exists() for name in (MANIFEST, "learner.pt", "state.pt", "config.json")):
        if not root.name.isdigit():
            raise CheckpointError(f"checkpoint directory {root} is not named by its env step "
                                  f"(results/models/<token>/<t_env>/); rename it to the step it was saved at")
        reason = incomplete_reason(root)
        if reason:
            raise CheckpointError(f"checkpoint {root} is incomplete: {reason}")
        return root
    steps = sorted(int(p.name) for p in root.iterdir() if p.is_dir() and p.name.isdigit())
    reasons = {step: incomplete_reason(root / str(step)) for step in steps}
    complete = [step for step in steps if not reasons[step]]
    if not complete:
        found = "; ".join(f"{step}/: {reasons[step]}" for step in steps) or "none"
        raise CheckpointError(f"{root} holds no complete <t_env> checkpoint directory (found: {found})")
    step = max(complete) if load_step == 0 else min(complete, key=lambda s: abs(s - load_step))
    skipped = [s for s in steps if reasons[s] and s > step]
    if skipped:
        logging.getLogger("diomix").warning(
            f"skipping incomplete checkpoints {', '.join(f'{s}/ ({reasons[s]})' for s in skipped)} in {root}")
    return root / str(step)


def read_checkpoint_config(path: Path) -> dict[str, Any]:
    """The ``config.json`` of a checkpoint directory, verified against its manifest."""
    path = Path(path) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"{path.parent} is not a full-state checkpoint (config.json is needed to resume)")
    verify_file(path)
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"cannot read {path}: {err}") from err
    if not isinstance(saved, dict):
        raise CheckpointError(f"{path} must hold a JSON object of config keys, got {type(saved).__name__}")
    return saved


def checkpoint_steps(models_dir: Path) -> list[int]:
    """The steps of the ``<t_env>`` directories in ``models_dir``, ascending."""
    return sorted(int(p.name) for p in Path(models_dir).iterdir() if p.is_dir() and p.name.isdigit())


def complete_steps(models_dir: Path) -> list[int]:
    """The steps of the *complete* checkpoints in ``models_dir``, ascending; a directory whose
    manifest cannot even be read is not one."""
    complete = []
    for step in checkpoint_steps(models_dir):
        try:
            if not incomplete_reason(Path(models_dir) / str(step)):
                complete.append(step)
        except CheckpointError:
            pass
    return complete


def os_error_of(err: BaseException) -> OSError | None:
    """The OSError behind ``err``: torch.save reports a failed write of our file object as a
    RuntimeError of its zip writer, raised while the OSError (ENOSPC) is being handled."""
    while err is not None and not isinstance(err, OSError):
        err = err.__cause__ or err.__context__
    return err


def write_checkpoint_dir(models_dir: Path, t_env: int, write: Callable[[Path], None], keep: int,
                         also_keep: int | None = None) -> Path:
    """Create ``models_dir/<t_env>/`` atomically: ``write(tmp_dir)`` fills a hidden temporary
    directory, the manifest of checksums is added, and the directory is renamed into place; a
    kill at any point leaves either the previous checkpoints only or the complete new one. A
    failed write (disk full, read-only folder) removes the temporary directory and raises
    CheckpointWriteError naming the path and the cause. Keeps the newest ``keep`` complete checkpoints
    (0: all), the one of step ``also_keep`` and the one just written. Rotation counts and deletes complete
    checkpoints only: a step directory that is not one (damaged, hand-made, written before checksums) is
    never loaded, so counting it could push out the last loadable one, and it is left to inspect."""
    models_dir = Path(models_dir)
    tmp = models_dir / f".{t_env}.tmp"
    final = models_dir / str(t_env)
    try:
        models_dir.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        write(tmp)
        write_manifest(tmp)
    except (OSError, RuntimeError) as raised:
        shutil.rmtree(tmp, ignore_errors=True)
        err = os_error_of(raised)
        if err is None:
            raise
        cause = "no space left on device" if err.errno == errno.ENOSPC else (err.strerror or str(err))
        kept = [s for s in checkpoint_steps(models_dir) if s != t_env] if models_dir.is_dir() else []
        note = f"the previous checkpoint {models_dir / str(kept[-1])} is kept" if kept else "no earlier checkpoint exists"
        raise CheckpointWriteError(f"cannot write checkpoint {err.filename or tmp}: {cause}; "
                                   f"removed the partial {tmp}; {note}") from err
    if final.exists():
        # Swap by renames, never delete in place: a kill mid-delete would leave a partial <t_env>/.
        old = models_dir / f".{t_env}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old)
    else:
        os.replace(tmp, final)
    if keep > 0:
        for step in complete_steps(models_dir)[:-keep]:
            if step not in (t_env, also_keep):
                shutil.rmtree(models_dir / str(step))
    return final
