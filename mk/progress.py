"""Run a command with a progress bar over its output lines (the builds' compile steps; make env's pip).

    python mk/progress.py --desc TEXT --count REGEX [--total N] [--done TEXT] [--quiet REGEX] [--silent] [--unit U] -- COMMAND...

Every output line of COMMAND is passed through (above the bar) unless --silent (then only the
last 40 lines are shown, and only if COMMAND fails); each line matching --count advances the bar
towards --total. Lines matching --quiet are dropped (pip's notices about absent local indexes).
The exit status is COMMAND's; --done is printed after a success.
The bar follows feasctrl_tools/progress.py (stderr, shown on a terminal or with FEASCTRL_PROGRESS=1).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from feasctrl_tools.progress import bar  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mk/progress.py", description=__doc__.splitlines()[0])
    ap.add_argument("--desc", required=True)
    ap.add_argument("--count", required=True, type=re.compile)
    ap.add_argument("--total", type=int, default=None)
    ap.add_argument("--done", default=None)
    ap.add_argument("--quiet", type=re.compile, default=None)
    ap.add_argument("--silent", action="store_true")
    ap.add_argument("--unit", default="step")
    ap.add_argument("command", nargs=argparse.REMAINDER)
    a = ap.parse_args(argv)
    cmd = a.command[1:] if a.command[:1] == ["--"] else a.command
    # close_fds=False: a sub-make keeps make's jobserver
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                         close_fds=False)
    tail: list[str] = []
    with bar(total=a.total or None, desc=a.desc, unit=a.unit) as pb:
        for line in p.stdout:
            line = line.rstrip("\n")
            if a.quiet is not None and a.quiet.search(line):
                continue
            if a.silent:
                tail = (tail + [line])[-40:]
            elif pb.disable:
                print(line, flush=True)
            else:
                pb.write(line)
            if a.count.search(line):
                pb.update()
    rc = p.wait()
    if rc != 0 and tail:
        print("\n".join(tail), file=sys.stderr, flush=True)
    if rc == 0 and a.done:
        print(a.done, flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
