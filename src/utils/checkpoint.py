"""Checkpoint files: atomic writes and loads that name what is wrong."""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any, Callable

import torch


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable, or does not fit the model."""


def save_state_dicts(states: dict[str, Any], path: Path) -> None:
    """``torch.save`` to a temporary file in the same directory, then rename over ``path``, so a
    kill during the write never leaves a half-written file under the final name."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(states, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_state_dicts(path: Path, modules: dict[str, torch.nn.Module]) -> dict[str, Any]:
    """Load ``path`` and copy its state dicts into ``modules`` (by name); return all entries.

    Raises CheckpointError naming the path for a missing or unreadable file, and naming the
    module and tensor for a missing entry or a shape mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint file not found: {path}")
    try:
        states = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:
        raise CheckpointError(f"cannot read checkpoint {path}: {type(err).__name__}: {err}") from err
    if not isinstance(states, dict):
        raise CheckpointError(f"checkpoint {path} does not hold a dict of states")
    for name, module in modules.items():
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
    return states


def find_checkpoint(path: str | Path, load_step: int = 0) -> Path:
    """Resolve ``path`` to one ``<t_env>`` checkpoint directory.

    ``path`` is either a checkpoint directory itself (it holds ``learner.pt``) or a run's
    ``results/models/<token>`` directory, in which case the newest complete checkpoint is taken
    for ``load_step`` 0, else the one closest to ``load_step``. Partial writes (``.<t>.tmp``)
    are never picked.
    """
    root = Path(path)
    if not root.is_dir():
        raise CheckpointError(f"checkpoint path does not exist or is not a directory: {root}")
    if (root / "learner.pt").is_file():
        return root
    steps = sorted(int(p.name) for p in root.iterdir() if p.is_dir() and p.name.isdigit())
    if not steps:
        raise CheckpointError(f"{root} holds no <t_env> checkpoint directories")
    step = max(steps) if load_step == 0 else min(steps, key=lambda s: abs(s - load_step))
    return root / str(step)


def write_checkpoint_dir(models_dir: Path, t_env: int, write: Callable[[Path], None], keep: int) -> Path:
    """Create ``models_dir/<t_env>/`` atomically: ``write(tmp_dir)`` fills a hidden temporary
    directory, which is then renamed into place; a kill at any point leaves either the previous
    checkpoints only or the complete new one. Keeps the newest ``keep`` checkpoints (0: all)."""
    models_dir = Path(models_dir)
    models_dir.mkdir(parents=True, exist_ok=True)
    tmp = models_dir / f".{t_env}.tmp"
    final = models_dir / str(t_env)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    write(tmp)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    if keep > 0:
        steps = sorted(int(p.name) for p in models_dir.iterdir() if p.is_dir() and p.name.isdigit())
        for step in steps[:-keep]:
            shutil.rmtree(models_dir / str(step))
    return final
