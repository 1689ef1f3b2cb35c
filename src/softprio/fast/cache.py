"""Where the compiled tick's machine code is cached, and whether this installation has it yet
(read by every compiled controller; written by ``softprio compile``)."""

from __future__ import annotations

import os
from pathlib import Path

from softprio.version import __version__


def cache_location() -> str:
    """Where Numba keeps the compiled kernels: NUMBA_CACHE_DIR when set, else the
    ``__pycache__`` folders next to softprio's sources (or Numba's per-user fallback when those
    are not writable)."""
    from numba.core.config import CACHE_DIR

    return os.environ.get("NUMBA_CACHE_DIR") or CACHE_DIR or "__pycache__ next to softprio's sources"


def marker_path() -> Path | None:
    """A file that says this installation's Numba cache holds softprio's kernels (written after
    the first controller was built, or by ``softprio compile``); None where it cannot be written."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).parent / "__pycache__")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return folder / f"softprio-{__version__}.compiled" if os.access(folder, os.W_OK) else None


_COMPILING = False


def compiling() -> bool:
    """Whether :func:`compile_all` is running (its controllers then say nothing of their own)."""
    return _COMPILING


def set_compiling(on: bool) -> None:
    """Set by :func:`softprio.precompile.compile_all` while it runs."""
    global _COMPILING
    _COMPILING = on
