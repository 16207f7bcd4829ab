"""What the committed JSON archives (runs: runs/archive.py, option traces:
utils/trace_archive.py) share: a ``{"format", "version", <list>}`` file, read with its header
checked, written atomically with one entry per line."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def read_entries(path: Path, kind: str, fmt: str, version: int, key: str, error: type[Exception]) -> list[Any]:
    """The raw ``key`` list of the ``kind`` archive at ``path`` ([] when the file does not exist
    yet), after checking that it is JSON with this ``fmt`` and ``version``; ``error`` names the file."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise error(f"{kind} {path}: cannot read it as JSON ({err})") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise error(f"{kind} {path}: not a {kind} (no \"format\": \"{fmt}\")")
    if data.get("version") != version:
        raise error(f"{kind} {path}: version {data.get('version')!r}, this code reads version {version}")
    entries = data.get(key)
    if not isinstance(entries, list):
        raise error(f"{kind} {path}: \"{key}\" must be a list")
    return entries


def write_entries(path: Path, fmt: str, version: int, key: str, entries: list[dict],
                  separators: tuple[str, str] | None = None) -> Path:
    """Write ``entries`` under ``key`` to ``path`` atomically (a temporary file renamed over it, so a
    kill mid-write leaves the previous archive); returns ``path``. One entry per line, so that a
    session that adds entries adds lines to the diff."""
    path = Path(path)
    lines = ",\n".join(json.dumps(e, sort_keys=separators is None, separators=separators) for e in entries)
    text = f'{{"format": {json.dumps(fmt)}, "version": {version}, "{key}": [\n{lines}\n]}}'
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text + "\n")
    os.replace(tmp, path)
    return path
