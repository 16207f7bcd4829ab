"""The numba decorator of the SMAX kernels, with a disk cache that also works from a read-only checkout.

``kernel`` is ``numba.njit(cache=True, nogil=True)``: compiled on first use, then loaded from disk.
numba looks for a writable cache in ``NUMBA_CACHE_DIR``, then ``__pycache__`` beside this file,
then the user's cache folder (``~/.cache/numba``); when none of them is writable (read-only
source tree and home, as in some CI sandboxes) the cache goes to a per-user temporary folder, so
that importing the env never fails and the compile cost is paid once per machine.

numba keys a cached function on its own file only, so a kernel calling a kernel of another file
would keep a stale compiled copy after that file changes. Every kernel's cache is therefore keyed
on the contents of all the kernel files of this package (``*kernel*.py`` and this file): editing
any of them recompiles them all.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Callable

import numba
from numba.core.registry import CPUDispatcher
from numba.misc.appdirs import AppDirs

_HERE = Path(__file__).resolve().parent


def _writable(folder: Path) -> bool:
    """Whether files can be created in ``folder`` (made if missing)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _fallback_cache_dir() -> Path | None:
    """A temporary cache folder when numba's own locations are all read-only, else None."""
    if numba.config.CACHE_DIR:
        return None
    user_cache = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    if _writable(_HERE / "__pycache__") or _writable(user_cache):
        return None
    return Path(tempfile.gettempdir()) / f"diomix-numba-cache-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def core_stamp() -> str:
    """SHA-256 of this file and every ``*kernel*.py`` file beside it, in name order."""
    digest = hashlib.sha256()
    for path in [Path(__file__).resolve()] + sorted(_HERE.glob("*kernel*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


_fallback = _fallback_cache_dir()
if _fallback is not None:
    numba.config.CACHE_DIR = str(_fallback)
_STAMP = core_stamp()


def kernel(func: Callable | None = None, *, inline: bool = False) -> CPUDispatcher | Callable[[Callable], CPUDispatcher]:
    """``numba.njit(cache=True, nogil=True)``, its disk cache keyed on ``core_stamp()``.

    ``@kernel(inline=True)``: numba inlines the function into each compiled caller
    (``inline="always"``, at the level of numba's IR). The per-env kernels are inlined so into the
    loops over the envs that call them (measured: a fused ``SMAXEnv`` step 5-10 % faster than with
    calls), and a caller that passes a constant flag gets a copy with the flag's branches folded
    away (one statement of a rule, no branch left in the hot loops for either value).
    """
    def build(f: Callable) -> CPUDispatcher:
        dispatcher = numba.njit(cache=True, nogil=True, inline="always" if inline else "never")(f)
        # numba's own stamp is the (mtime, size) of f's file; the index stores ours instead
        dispatcher._cache._cache_file._source_stamp = _STAMP
        return dispatcher

    return build if func is None else build(func)
