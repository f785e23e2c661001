"""Emit CasADi functions as C: one source file per function (so that ``make -j`` compiles the
model and the QCQP's functions in parallel: they are most of a build's time), one header for them all,
CSE on, scalar and int types explicit.

The generated functions take their inputs and outputs as dense arrays,
matrices column-major (CasADi's layout); the C runtime sizes the work
vectors from the ``*_SZ_*`` macros emitted beside them, so nothing is
allocated.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from .render import render


# The libm functions CasADi's C code may call.
_LIBM = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log", "pow", "sqrt",
         "fabs", "fmax", "fmin", "floor", "ceil", "fmod", "erf", "copysign")


@dataclass
class EmittedFunctions:
    sources: dict[str, str]          # file name -> C source, one per function
    header: str
    work_sizes: dict[str, dict[str, int]]


def dense_function(name: str, inputs: list[tuple[str, ca.SX]], outputs: list[tuple[str, ca.SX]]) -> ca.Function:
    """A CasADi Function with dense outputs and common-subexpression elimination."""
    return ca.Function(name, [e for _, e in inputs], [ca.densify(e) for _, e in outputs],
                       [n for n, _ in inputs], [n for n, _ in outputs], {"cse": True})


# CasADi's scalar helpers (casadi_sq, casadi_fmax, ...) and the function's locals: the function's
# arithmetic, FEASCTRL_CASADI_W (casadi_prelude.c.in), where the pointers to its inputs and outputs
# keep casadi_real. In a double build and in a float build without the option both are feasctrl_real.
_HELPER = re.compile(r"^casadi_real (casadi_\w+\(.*)$", re.M)
_LOCALS = re.compile(r"^  casadi_real (a\w+(?:, a\w+)*;)$", re.M)


def _function_source(stem: str, f: ca.Function, prelude: str) -> str:
    opts = {"with_header": False, "casadi_real": "feasctrl_real", "casadi_int": "int", "verbose": False}
    cg = ca.CodeGenerator(f"{stem}.c", opts)
    cg.add(f)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        text = (Path(tmp) / f"{stem}.c").read_text()
    text = _HELPER.sub(lambda m: "FEASCTRL_CASADI_W " + m.group(1).replace("casadi_real", "FEASCTRL_CASADI_W"), text)
    text, n = _LOCALS.subn(r"  FEASCTRL_CASADI_W \1", text)
    if n == 0 and f.n_out() and "casadi_real a" in text:
        raise ValueError(f"{stem}: CasADi's locals not recognised (its code layout changed?)")
    return prelude + text


def double_macro(fn: str) -> str:
    """The macro that makes a float build compute function ``fn`` (``clf``, ``model``, ...) in double."""
    return "FEASCTRL_CASADI_DOUBLE_" + fn.upper()


def emit_functions(file_stem: str, functions: list[ca.Function], banner: str) -> EmittedFunctions:
    """Generate ``<file_stem>_<function>.c`` per function and ``<file_stem>.h`` declaring them all and
    their work sizes. ``function`` is the function's name less the robot's prefix (``file_stem`` up to
    its last ``_casadi``), so biped3d's model is ``feasctrl_biped3d_casadi_model.c``."""
    # casadi_real is feasctrl_real: the one scalar switch. In the float build
    # the libm calls CasADi emits become their C99 float forms (sinf, ...),
    # so an FPU without double precision never sees a double operation.
    float_math = "\n".join(f"#define {f}(...) {f}f(__VA_ARGS__)" for f in _LIBM)
    prefix = file_stem[: file_stem.rindex("_casadi")] + "_"
    sources = {}
    for f in functions:
        if not f.name().startswith(prefix):
            raise ValueError(f"CasADi function {f.name()!r} lacks the robot's prefix {prefix!r}")
        fn = f.name()[len(prefix):]
        stem = f"{file_stem}_{fn}"
        prelude = render("casadi_prelude.c.in", banner=banner, float_math=float_math, fn=fn,
                         double_macro=double_macro(fn))
        sources[f"{stem}.c"] = _function_source(stem, f, prelude)
    guard = file_stem.upper() + "_H"
    sizes, decls = {}, []
    for f in functions:
        nm = f.name()
        sizes[nm] = dict(arg=f.sz_arg(), res=f.sz_res(), iw=f.sz_iw(), w=f.sz_w())
        decls.append(render(
            "casadi_function.h.in", name=nm, upper=nm.upper(),
            sig=", ".join(f"{f.name_in(i)}[{f.numel_in(i)}]" for i in range(f.n_in())),
            outs=", ".join(f"{f.name_out(i)}[{f.numel_out(i)}]" for i in range(f.n_out())),
            sz_arg=sizes[nm]["arg"], sz_res=sizes[nm]["res"], sz_iw=max(1, sizes[nm]["iw"]),
            sz_w=max(1, sizes[nm]["w"])))
    header = render("casadi.h.in", banner=banner, guard=guard, functions="".join(decls))
    return EmittedFunctions(sources=sources, header=header, work_sizes=sizes)
