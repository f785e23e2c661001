"""Which venv a make call from Python should use.

The Makefile's ``VENV ?= .venv`` makes and installs the checkout's own venv when it is missing. Run from
another checkout's venv (a git worktree using the main checkout's), every make call would then create and
install a second one. ``override(root)`` is the running interpreter's venv where it is a venv other than
``root/.venv``, else None (the checkout's own .venv, ``make test`` on a fresh clone, or no venv at all:
make's default stands).
"""

from __future__ import annotations

import sys
from pathlib import Path


def override(root: Path) -> str | None:
    venv = Path(sys.prefix).resolve()
    if sys.prefix == sys.base_prefix or not (venv / "bin" / "python").exists():
        return None
    return None if venv == (Path(root) / ".venv").resolve() else str(venv)
