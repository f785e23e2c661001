"""Load a robot's libfeasctrl through cffi (API mode): the one module that owns ``ffi, lib``.

The cdef is the library's own public header, run through the C preprocessor
with ``FEASCTRL_CDEF`` defined (which hides the private fields of
``feasctrl_t`` behind cffi's ``...``), and the extension module is compiled
against that same header, so the compiler checks every declaration. The
module links ``build/<robot>/lib/libfeasctrl.so`` as firmware would link
the library; its name carries a hash of the header and the library, so a
rebuilt library gets a fresh module.

    lib = load_library("biped2d")          # one call per robot
    ctrl = CController(lib, enable_reset=0)
    u, info = ctrl.step(t, x)
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from dataclasses import dataclass, make_dataclass
from pathlib import Path

import cffi
import numpy as np

from feasctrl_tools.capi import preprocess, public_header

ROOT = Path(__file__).resolve().parent.parent
BUILD_ROOT = ROOT / "build"

# The names and numbers of feasctrl.h, from the header itself (feasctrl_tools.capi): the scalar
# fields of feasctrl_info_t in its order (mu, the array, is CInfo's last field), the policies.
HEADER = public_header()
INFO_FIELDS = HEADER.fields("info", scalar=True)


class LibraryNotBuilt(RuntimeError):
    pass


@dataclass
class Library:
    """A loaded libfeasctrl: its cffi ``ffi`` and ``lib``, and the robot's dimensions."""

    robot: str
    build: Path
    ffi: cffi.FFI
    lib: object
    real: str  # "double" or "float"

    @property
    def nq(self) -> int:
        return self.lib.feasctrl_nq()

    @property
    def nx(self) -> int:
        return self.lib.feasctrl_nx()

    @property
    def nu(self) -> int:
        return self.lib.feasctrl_nu()

    @property
    def ny(self) -> int:
        return self.lib.feasctrl_ny()

    @property
    def nalpha(self) -> int:
        return self.lib.feasctrl_nalpha()

    @property
    def nrows(self) -> int:
        return self.lib.feasctrl_nrows()

    def array(self, values_or_n) -> object:
        """A new feasctrl_real[] (from values, or n zeros)."""
        if isinstance(values_or_n, int):
            return self.ffi.new("feasctrl_real[]", values_or_n)
        return self.ffi.new("feasctrl_real[]", [float(v) for v in np.ravel(values_or_n)])

    def to_numpy(self, cdata, n: int) -> np.ndarray:
        return np.frombuffer(self.ffi.buffer(cdata, n * self.ffi.sizeof("feasctrl_real")),
                             dtype=np.float32 if self.real == "float" else np.float64, count=n).astype(float)

    def u_max(self) -> np.ndarray:
        a = self.array(self.nu)
        self.lib.feasctrl_u_max(a)
        return self.to_numpy(a, self.nu)

    def nominal_alpha(self) -> np.ndarray:
        a = self.array(self.nalpha)
        self.lib.feasctrl_nominal_alpha(a)
        return self.to_numpy(a, self.nalpha)

    def nominal_state(self) -> np.ndarray:
        """The robot's nominal post-impact state x0 (feasctrl_nominal_state), emitted by codegen."""
        a = self.array(self.nx)
        self.lib.feasctrl_nominal_state(a)
        return self.to_numpy(a, self.nx)

    def status_message(self, status: int) -> str:
        return self.ffi.string(self.lib.feasctrl_status_message(status)).decode()


def _cdef(include: Path, cc: str = "cc") -> str:
    return preprocess([include], cc)


_loaded: dict[Path, Library] = {}
# The build each robot's library was first loaded from in this process. Two builds of one robot share the shared
# object's soname (libfeasctrl-<robot>.so.0), and the dynamic loader binds the second cffi module to the first
# library it loaded under that name: the second build's calls would silently run the first's code.
_soname_build: dict[str, Path] = {}


def load_library(robot: str = "biped2d", build: Path | None = None) -> Library:
    """Load ``build/<robot>`` (built by ``make build ROBOT=<robot>``), compiling its cffi module once."""
    build = Path(build) if build is not None else BUILD_ROOT / robot
    build = build.resolve()
    if build in _loaded:
        return _loaded[build]
    if _soname_build.get(robot, build) != build:
        raise RuntimeError(f"{robot}'s library is already loaded from {_soname_build[robot]} in this process; "
                           f"{build} shares its soname, so the loader would run the first one's code: load it in a "
                           f"process of its own (or give the variant its own robot name)")
    include, libdir = build / "include", build / "lib"
    so = libdir / "libfeasctrl.so"
    if not (include / "feasctrl.h").is_file() or not so.is_file():
        raise LibraryNotBuilt(f"{build} has no libfeasctrl: run `make build ROBOT={robot}`")
    cdef = _cdef(include)
    digest = hashlib.sha256(cdef.encode() + so.read_bytes()).hexdigest()[:12]
    modname = f"_feasctrl_{robot.replace('-', '_')}_{digest}"
    pydir = build / "python"
    pydir.mkdir(parents=True, exist_ok=True)
    if not list(pydir.glob(f"{modname}*.so")):
        ffi = cffi.FFI()
        ffi.cdef(cdef)
        ffi.set_source(modname, '#include "feasctrl.h"', include_dirs=[str(include)], library_dirs=[str(libdir)],
                       libraries=[f":libfeasctrl.so"], extra_link_args=[f"-Wl,-rpath,{libdir}"],
                       extra_compile_args=["-std=c99"])
        ffi.compile(tmpdir=str(pydir), verbose=False)
    path = next(pydir.glob(f"{modname}*.so"))
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    real = "float" if mod.ffi.sizeof("feasctrl_real") == 4 else "double"
    lib = Library(robot=robot, build=build, ffi=mod.ffi, lib=mod.lib, real=real)
    _loaded[build] = lib
    _soname_build[robot] = build
    return lib


# What a tick did (feasctrl_info_t): its scalar fields as ints and floats, then mu as an array.
CInfo = make_dataclass("CInfo", [(f.name, int if f.kind == "int" else float) for f in HEADER.info_fields
                                 if f.length is None] + [("mu", np.ndarray)])
CInfo.__module__ = __name__   # (make_dataclass would name another module: pickling finds it here)

POLICIES = dict(HEADER.policies)   # feasctrl_config_t.infeasible_policy: FEASCTRL_POLICY_<NAME> as "name"


class CController:
    """A feasctrl_t owned from Python: ``step(t, x) -> (u, CInfo)``.

    ``infeasible_policy``: "relaxed" (the default, the CLF-relaxed QP) or
    "naive" (the paper's CLF-QP without its input rows, u clipped), or the
    raw integer (to test the library's validation)."""

    def __init__(self, lib: Library, alpha0=None, omega_star: float | None = None, enable_reset: int = 1,
                 u_max=None, infeasible_policy: str | int = "relaxed", reset_budget: int | None = None):
        self.L = lib
        ffi, c = lib.ffi, lib.lib
        self.ctx = ffi.new("feasctrl_t *")
        cfg = ffi.new("feasctrl_config_t *")
        c.feasctrl_default_config(cfg)
        self._alpha0 = None
        if alpha0 is not None:
            self._alpha0 = lib.array(alpha0)
            cfg.alpha0 = self._alpha0
        if omega_star is not None:
            cfg.omega_star = omega_star
        self._u_max = None
        self.u_max = lib.u_max if u_max is None else np.asarray(u_max, float).copy()
        if u_max is not None:
            self._u_max = lib.array(u_max)
            cfg.u_max = self._u_max
        cfg.enable_reset = enable_reset
        cfg.infeasible_policy = (POLICIES[infeasible_policy] if isinstance(infeasible_policy, str)
                                 else int(infeasible_policy))
        if reset_budget is not None:     # else the spec's [solver].reset_budget (feasctrl_default_config)
            cfg.reset_budget = int(reset_budget)
        st = c.feasctrl_init(self.ctx, cfg)
        if st != 0:
            raise ValueError(f"feasctrl_init: {lib.status_message(st)} ({st})")
        self._x = lib.array(lib.nx)
        self._u = lib.array(lib.nu)
        self._info = ffi.new("feasctrl_info_t *")

    def step(self, t: float, x) -> tuple[np.ndarray, CInfo]:
        L = self.L
        xa = np.asarray(x, float)
        for i in range(L.nx):
            self._x[i] = xa[i]
        st = L.lib.feasctrl_step(self.ctx, t, self._x, self._u, self._info)
        inf = self._info
        info = CInfo(**{f: getattr(inf, f) for f in INFO_FIELDS}, mu=np.array([inf.mu[i] for i in range(L.ny)]))
        assert info.status == st
        return L.to_numpy(self._u, L.nu), info

    def relabel(self, x) -> np.ndarray:
        """feasctrl_relabel_state: the spec's leg swap (R q, R qdot) of x, as firmware calls it."""
        L = self.L
        out = L.array(L.nx)
        st = L.lib.feasctrl_relabel_state(L.array(np.asarray(x, float)), out)
        if st != 0:
            raise ValueError(f"feasctrl_relabel_state: {L.status_message(st)} ({st})")
        return L.to_numpy(out, L.nx)

    def begin_step(self, x) -> int:
        """feasctrl_begin_step: a new step from the (relabelled) post-impact state x; returns the status."""
        L = self.L
        return int(L.lib.feasctrl_begin_step(self.ctx, L.array(np.asarray(x, float))))

    def set_stance(self, leg: int) -> int:
        """feasctrl_set_stance: the stance leg (0 or 1) of the step in progress; returns the status."""
        return int(self.L.lib.feasctrl_set_stance(self.ctx, int(leg)))

    def forget_torque(self) -> int:
        """feasctrl_forget_torque: no slew-rate rows or torque-rate cost on the next tick; returns the status."""
        return int(self.L.lib.feasctrl_forget_torque(self.ctx))

    def rate_width(self, t: float, x) -> tuple[float, float]:
        """feasctrl_rate_width: (the rate-aware width, its input rows' cap) at (t, x) for the current alpha and last
        torque (NaN, NaN without a last torque); the controller's state is unchanged."""
        L = self.L
        w, cap = L.ffi.new("feasctrl_real *"), L.ffi.new("feasctrl_real *")
        st = L.lib.feasctrl_rate_width(self.ctx, t, L.array(np.asarray(x, float)), w, cap)
        if st < 0:
            raise ValueError(f"feasctrl_rate_width: {L.status_message(st)} ({st})")
        return float(w[0]), float(cap[0])

    @property
    def alpha(self) -> np.ndarray:
        a = self.L.array(self.L.nalpha)
        self.L.lib.feasctrl_get_alpha(self.ctx, a)
        return self.L.to_numpy(a, self.L.nalpha)

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        L, ny = self.L, self.L.ny
        a, b, c = L.array(ny), L.array(ny), L.array(ny)
        st = L.lib.feasctrl_desired(self.ctx, t, a, b, c)
        if st != 0:
            raise ValueError(L.status_message(st))
        return L.to_numpy(a, ny), L.to_numpy(b, ny), L.to_numpy(c, ny)

    def reset_solve(self, t: float, x) -> tuple[np.ndarray, dict]:
        """The QCQP (24) at (t, x) for the current alpha, as a reset would solve it (state unchanged)."""
        L = self.L
        xa = L.array(np.asarray(x, float))
        a = L.array(L.nalpha)
        r = L.ffi.new("feasctrl_reset_info_t *")
        st = L.lib.feasctrl_reset_solve(self.ctx, t, xa, a, r)
        if st < 0:
            raise ValueError(L.status_message(st))
        return L.to_numpy(a, L.nalpha), {"status": r.status, "iterations": r.iterations, "objective": r.objective,
                                          "w": r.w, "violation": r.violation}

    def last_qp(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        L = self.L
        nr, ny = L.nrows, L.ny
        A, b, lam = L.array(nr * ny), L.array(nr), L.array(nr)
        st = L.lib.feasctrl_last_qp(self.ctx, A, b, lam)
        if st != 0:
            raise ValueError(L.status_message(st))
        return L.to_numpy(A, nr * ny).reshape(nr, ny), L.to_numpy(b, nr), L.to_numpy(lam, nr)
