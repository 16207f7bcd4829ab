"""What a sweep tells the run it launches, through environment variables of its subprocess.

A run started by ``src/sweep.py`` gets a token fixed by its spec (``DIOMIX_RUN_TOKEN``), so that
a rerun of the sweep finds its checkpoints under ``results/models/<token>/``, and the Ray node
it was placed on (``DIOMIX_RAY_NODE_ID``, ``DIOMIX_RAY_NODE_IP``), recorded in its sacred info.
Runs started by hand have none of these and keep their time-stamped tokens.
"""
from __future__ import annotations

import os

TOKEN_VAR = "DIOMIX_RUN_TOKEN"
NODE_ID_VAR = "DIOMIX_RAY_NODE_ID"
NODE_IP_VAR = "DIOMIX_RAY_NODE_IP"
# sacred copies these into run.json's host.ENV when the run starts (before its first heartbeat,
# which is when sacred first writes the run's info), so a sweep can tell its own records at once.
CAPTURED = (TOKEN_VAR, NODE_ID_VAR, NODE_IP_VAR)


def token_from_env() -> str | None:
    """The token a sweep chose for this run, None outside a sweep; raises ValueError for one
    that is not a single folder name."""
    token = os.environ.get(TOKEN_VAR, "")
    if not token:
        return None
    if "/" in token or token.startswith("."):
        raise ValueError(f"{TOKEN_VAR}={token!r}: a run token is one folder name (no '/', no leading '.')")
    return token


def node_info() -> dict[str, str]:
    """``{"node_id": ..., "node_ip": ...}`` of the Ray node a sweep placed this run on ({} outside one)."""
    pairs = (("node_id", NODE_ID_VAR), ("node_ip", NODE_IP_VAR))
    return {key: os.environ[var] for key, var in pairs if os.environ.get(var)}
