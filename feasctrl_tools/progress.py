"""Progress bars of the long jobs (tqdm, on stderr): generation, the demo's and the walk's runs, bench, HIL.

Shown when stderr is a terminal; ``FEASCTRL_PROGRESS=1`` shows them anyway (a log that wants
them), ``FEASCTRL_PROGRESS=0`` hides them. Text the jobs print goes to stdout, the bars to
stderr, so that a closing summary is never interleaved with a bar.
"""

from __future__ import annotations

import os
import sys

from tqdm import tqdm


def enabled() -> bool:
    v = os.environ.get("FEASCTRL_PROGRESS", "")
    if v in ("0", "1"):
        return v == "1"
    return sys.stderr.isatty()


def bar(iterable=None, **kw) -> tqdm:
    """tqdm with the project's defaults: stderr, off unless enabled(), kept on screen when done."""
    kw.setdefault("disable", not enabled())
    kw.setdefault("file", sys.stderr)
    kw.setdefault("dynamic_ncols", True)
    kw.setdefault("leave", True)
    return tqdm(iterable, **kw)
