"""The layout of a results folder (``local_results_path``), spelled out here only: every module
that writes or reads a run's or a sweep's files there asks a ``ResultsFolder`` for the path.

    sacred/<env label>/<alg name>/<id>/    a run's sacred record (run.json, config.json, metrics.json)
    models/<token>/<t_env>/                its checkpoints; models/<token>/.lock its lock (runs/lock.py)
    tb_logs/<token>/                       its TensorBoard events
    option_traces/<token>/<t_env>.csv      the option traces of its test phases
    sweep_logs/<key>.log                   the console output of a sweep's run of spec <key>
    sweep_logs/claims/<key>/               the claim of spec <key> (a run lock: sweeps/task.py)

The env label and the token are the run's names (runs/names.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from runs.names import env_label

MODELS = "models"


class ResultsFolder:
    """The paths of one results folder; ``root`` as given (relative paths stay relative)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    @property
    def sacred(self) -> Path:
        return self.root / "sacred"

    def sacred_dir(self, config: dict[str, Any]) -> Path:
        """Where sacred numbers the records of ``config``'s env and algorithm."""
        return self.sacred / env_label(config) / config["name"]

    def sacred_run_files(self) -> list[Path]:
        """The ``run.json`` of every sacred record in the folder, sorted."""
        return sorted(self.root.glob("sacred/*/*/*/run.json"))

    @property
    def models(self) -> Path:
        return self.root / MODELS

    def models_dir(self, token: str) -> Path:
        """The run's checkpoints and its lock."""
        return self.models / token

    @property
    def tb_logs(self) -> Path:
        return self.root / "tb_logs"

    def tb_dir(self, token: str) -> Path:
        return self.tb_logs / token

    @property
    def option_traces(self) -> Path:
        return self.root / "option_traces"

    def trace_file(self, token: str, t_env: int) -> Path:
        """The option traces of the test phase at ``t_env``."""
        return self.option_traces / token / f"{t_env}.csv"

    @property
    def sweep_logs(self) -> Path:
        return self.root / "sweep_logs"

    def sweep_log(self, key: str) -> Path:
        return self.sweep_logs / f"{key}.log"

    def claim_dir(self, key: str) -> Path:
        """The folder whose run lock is the claim of spec ``key``."""
        return self.sweep_logs / "claims" / key
