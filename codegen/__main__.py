"""Command line: ``python -m codegen generate ROBOT [--out generated]``, and ``python -m codegen new``.

``new NAME --urdf PATH --stance FRAME --swing FRAME [--lock JOINT=VALUE ...]`` writes a draft robot
folder codegen/robots/NAME/ from a URDF (codegen/scaffold.py).

Exit status 0 on success; 2 with a one-line message naming the file and the
field when the spec or URDF is refused (nothing in the output folder changes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from robot.errors import FeasctrlError
from .pipeline import generate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="generate generated/<robot>/ from codegen/robots/<robot>/")
    g.add_argument("robot", help="a robot name under codegen/robots/, or a robot folder")
    g.add_argument("--out", default="generated", type=Path, help="output root (default: generated)")
    nw = sub.add_parser("new", help="write a draft robot folder codegen/robots/NAME/ from a URDF")
    nw.add_argument("name")
    nw.add_argument("--urdf", required=True, type=Path)
    nw.add_argument("--stance", required=True, help="the stance foot's frame (the first step's)")
    nw.add_argument("--swing", required=True, help="the swing foot's frame")
    nw.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE",
                    help="lock a joint at a value (also a leg joint, e.g. a hip yaw); others off the legs lock at 0")
    nw.add_argument("--out", default=None, type=Path, help="robots folder (default: codegen/robots)")
    nw.add_argument("--force", action="store_true", help="overwrite an existing folder's two files")
    args = ap.parse_args(argv)
    if args.cmd == "new":
        from .scaffold import parse_locks, scaffold
        from robot.spec import ROBOTS_DIR
        try:
            folder = scaffold(args.name, args.urdf, args.stance, args.swing, parse_locks(args.lock),
                              args.out or ROBOTS_DIR, args.force)
        except FeasctrlError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(f"wrote {folder}/robot.toml and scenario.toml: check every field marked CHECK, then "
              f"`make demo ROBOT={args.name}`")
        return 0
    try:
        res = generate(args.robot, args.out)
    except FeasctrlError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"generated {res.folder} ({len(res.files)} files, inputs sha256 {res.inputs_sha256[:12]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
