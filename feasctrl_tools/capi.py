"""The public header ``feasctrl.h`` read through cffi: the one Python source of its names and numbers.

The header is run through the C preprocessor with ``FEASCTRL_CDEF`` defined
(which hides the private fields of ``feasctrl_t`` behind cffi's ``...``);
the result is the cdef that :mod:`sim_harness.library` compiles its module
from, and, parsed by an FFI that loads no library, the description below:

    h = public_header()             # c_runtime/include/feasctrl.h, no robot built
    h = public_header(build / "include")   # a built robot's staged header
    h.status["WARN_RESET_FAILED"]   # enum feasctrl_status, FEASCTRL_ dropped, sentinels apart
    h.reset_status["CONVERGED"]     # enum feasctrl_reset_status, FEASCTRL_RESET_ dropped
    h.policies["relaxed"]           # FEASCTRL_POLICY_* macros, lower-case
    h.codes.WARN_RESET_FAILED, h.codes.RESET_NONE   # the same, by attribute
    h.info_fields                   # feasctrl_info_t's fields in order: Field(name, kind, length)

Without a build, the generated headers that ``feasctrl.h`` includes (the
robot's dimensions, the build's configuration) are stood in for by empty
ones, and an array whose length is a robot dimension gets length 1: names,
kinds and values are the header's, lengths are not (they are the robot's).
"""

from __future__ import annotations

import functools
import re
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import cffi

ROOT = Path(__file__).resolve().parent.parent
RUNTIME_INCLUDE = ROOT / "c_runtime" / "include"
HEADER = "feasctrl.h"
# What the build writes next to the runtime's headers (Makefile, codegen): empty stand-ins
# when no robot is built. A new generated include in feasctrl.h fails public_header()
# (the preprocessor names the file) until it is added here.
GENERATED_INCLUDES = ("feasctrl_build_config.h", "feasctrl_robot_dims.h")

_ARRAY_OF_DIM = re.compile(r"\[[^\[\]]*\bFEASCTRL_\w+[^\[\]]*\]")
_POLICY = re.compile(r"^#define FEASCTRL_POLICY_(\w+)\s+(\S+)\s*$", re.M)


@dataclass(frozen=True)
class Field:
    """One field of a struct: kind "int" or "real" (feasctrl_real), and length (None: a scalar)."""

    name: str
    kind: str
    length: int | None = None


@dataclass(frozen=True)
class Header:
    include: Path
    cdef: str                         # the preprocessed header (FEASCTRL_CDEF), as cffi is given it
    real: str                         # "double" or "float"
    status: dict[str, int]            # enum feasctrl_status without FEASCTRL_ and without the sentinels
    status_sentinels: dict[str, int]  # WARN_LAST, ERR_LAST
    reset_status: dict[str, int]      # enum feasctrl_reset_status without FEASCTRL_RESET_
    policies: dict[str, int]          # FEASCTRL_POLICY_<NAME> as name.lower()
    info_fields: tuple[Field, ...]    # feasctrl_info_t
    reset_info_fields: tuple[Field, ...]  # feasctrl_reset_info_t

    @property
    def codes(self) -> SimpleNamespace:
        """The codes by attribute: codes.WARN_RESET_FAILED, codes.ERR_NULL; the reset statuses
        with their prefix (codes.RESET_CONVERGED, codes.RESET_NONE)."""
        return SimpleNamespace(**self.status, **{f"RESET_{k}": v for k, v in self.reset_status.items()})

    @property
    def warnings(self) -> frozenset[int]:
        return frozenset(v for v in self.status.values() if v > 0)

    @property
    def errors(self) -> frozenset[int]:
        return frozenset(v for v in self.status.values() if v < 0)

    def fields(self, struct: str, kind: str | None = None, scalar: bool | None = None) -> tuple[str, ...]:
        """Names of feasctrl_info_t's ("info") or feasctrl_reset_info_t's ("reset_info") fields, in order."""
        fs = {"info": self.info_fields, "reset_info": self.reset_info_fields}[struct]
        return tuple(f.name for f in fs if (kind is None or f.kind == kind)
                     and (scalar is None or (f.length is None) == scalar))


def preprocess(include_dirs, cc: str = "cc", dump_macros: bool = False, cdef: bool = True) -> str:
    """``cc -E -P -DFEASCTRL_CDEF`` of feasctrl.h, found in the first of include_dirs (-dM: its macros;
    cdef=False: without FEASCTRL_CDEF, so with feasctrl_t's private fields)."""
    include_dirs = [Path(d) for d in include_dirs]
    header = next((d / HEADER for d in include_dirs if (d / HEADER).is_file()), None)
    if header is None:
        raise FileNotFoundError(f"{HEADER} is in none of {[str(d) for d in include_dirs]}")
    cmd = [cc, "-E", "-P", *(["-dM"] if dump_macros else []), *(["-DFEASCTRL_CDEF"] if cdef else []),
           *(f"-I{d}" for d in include_dirs), str(header)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr[-2000:]}")
    return r.stdout


def _fields(ffi: cffi.FFI, struct: str) -> tuple[Field, ...]:
    out = []
    for name, f in ffi.typeof(struct).fields:
        t, length = f.type, None
        if t.kind == "array":
            t, length = t.item, t.length
        if t.kind != "primitive":
            raise TypeError(f"{struct}.{name}: {t.cname} is neither an int nor a feasctrl_real")
        kind = "int" if t.cname == "int" else "real" if t.cname in ("double", "float") else None
        if kind is None:
            raise TypeError(f"{struct}.{name}: {t.cname} is neither an int nor a feasctrl_real")
        out.append(Field(name, kind, length))
    return tuple(out)


def _enum(ffi: cffi.FFI, name: str, prefix: str) -> dict[str, int]:
    items = sorted(ffi.typeof(name).relements.items(), key=lambda kv: (kv[1] < 0, abs(kv[1])))
    bad = [k for k, _ in items if not k.startswith(prefix)]
    if bad:
        raise ValueError(f"{name}: {bad} do not start with {prefix}")
    return {k[len(prefix):]: v for k, v in items}


def read_header(include_dirs, cc: str = "cc") -> Header:
    """The header found in include_dirs (searched in order, as the compiler does), described."""
    include_dirs = [Path(d) for d in include_dirs]
    text = preprocess(include_dirs, cc)
    cdef = text
    ffi = cffi.FFI()
    # Lengths that are robot dimensions stay as the preprocessor left them when no dimensions
    # header is in the path (the stand-in is empty): length 1 here.
    ffi.cdef(_ARRAY_OF_DIM.sub("[1]", text))
    status = _enum(ffi, "enum feasctrl_status", "FEASCTRL_")
    sentinels = {k: v for k, v in status.items() if k.endswith("_LAST")}
    macros = preprocess(include_dirs, cc, dump_macros=True)
    policies = {k.lower(): int(v, 0) for k, v in _POLICY.findall(macros)}
    return Header(include=include_dirs[0], cdef=cdef, real=ffi.typeof("feasctrl_real").cname,
                  status={k: v for k, v in status.items() if k not in sentinels}, status_sentinels=sentinels,
                  reset_status=_enum(ffi, "enum feasctrl_reset_status", "FEASCTRL_RESET_"), policies=policies,
                  info_fields=_fields(ffi, "feasctrl_info_t"), reset_info_fields=_fields(ffi, "feasctrl_reset_info_t"))


# The system headers the private types pull in (OSQP's glob_opts.h, qdldl_types.h): their
# declarations are no part of any struct, and cffi cannot parse them.
_SYSTEM_STAND_INS = ("math.h", "limits.h")


def private_fields(include: Path, struct: str = "feasctrl_t", cc: str = "cc") -> tuple[str, ...]:
    """The field names, in order, of ``struct`` as a built robot's header (its include/) defines it,
    private fields included (feasctrl.h without FEASCTRL_CDEF: feasctrl_work.h and the solvers'
    types). Names only: array lengths the cdef cannot evaluate are read as 1."""
    with tempfile.TemporaryDirectory(prefix="feasctrl-capi-") as d:
        for name in _SYSTEM_STAND_INS:
            (Path(d) / name).write_text(f"/* stand-in for <{name}> (feasctrl_tools.capi) */\n")
        text = preprocess([Path(include), d], cc, cdef=False)
    ffi = cffi.FFI()
    ffi.cdef(re.sub(r"\[[^\[\]]*[^\[\]\d\s][^\[\]]*\]", "[1]", text))
    return tuple(name for name, _ in ffi.typeof(struct).fields)


def read_runtime_header(runtime_include: Path = RUNTIME_INCLUDE, cc: str = "cc") -> Header:
    """The runtime's own header (c_runtime/include/feasctrl.h), with no robot generated or built."""
    with tempfile.TemporaryDirectory(prefix="feasctrl-capi-") as d:
        for name in GENERATED_INCLUDES:
            if not (Path(runtime_include) / name).is_file():
                (Path(d) / name).write_text(f"/* stand-in for the build's {name} (feasctrl_tools.capi) */\n")
        return read_header([runtime_include, d], cc)


@functools.lru_cache(maxsize=None)
def _cached(include: str | None) -> Header:
    return read_runtime_header() if include is None else read_header([Path(include)])


def public_header(include: Path | None = None) -> Header:
    """The header of a build (its include/ directory), or with None the runtime's own (cached)."""
    return _cached(None if include is None else str(Path(include).resolve()))
