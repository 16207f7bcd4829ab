"""The names of a run: its env label (the folder of its sacred records) and its token (the folder
of its checkpoints, TensorBoard events and option traces: runs/layout.py)."""
from __future__ import annotations

import os
from datetime import datetime
from typing import Any

from sweeps.env import token_from_env


def env_label(config: dict[str, Any]) -> str:
    """``smax_3m`` for SMAX on 3m, else the env name: the results folder of a run."""
    map_name = config["env_args"].get("map_name")
    return f"{config['env']}_{map_name}" if map_name else config["env"]


def run_token(config: dict[str, Any], sacred_run) -> str:
    """The run's name under models/, tb_logs/ and option_traces/: alg, env, seed, start time,
    and the sacred run id (``_p<pid>`` without sacred), so that runs of one sweep that start in
    the same second never share a directory (their sacred ids differ within their results path).
    A sweep fixes the token of each run it launches (sweeps/env.py; sweeps/plan.py ``spec_token``),
    to find it again."""
    fixed = token_from_env()
    if fixed:
        return fixed
    run_id = getattr(sacred_run, "_id", None)
    suffix = f"r{run_id}" if run_id is not None else f"p{os.getpid()}"
    return f"{config['name']}_{env_label(config)}_seed{config['seed']}_{datetime.now():%Y-%m-%d_%H-%M-%S}_{suffix}"
