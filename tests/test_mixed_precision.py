"""Mixed precision in the float build: a generated CasADi function computed in double (make FLOAT=1
FLOAT_DOUBLE_FNS=...), its inputs and outputs float, gives the double function's results rounded to
float; the double build does not see the option at all."""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.emit_casadi import double_macro

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "biped3d"
GEN = ROOT / "generated" / ROBOT
CLF = GEN / f"feasctrl_{ROBOT}_casadi_clf.c"
NETA = 20   # biped3d: eta = (y - y^d, J qdot - ydot^d), 10 outputs

DRIVER = r"""
#include <stdio.h>
#include "feasctrl_real.h"
int feasctrl_biped3d_clf(const feasctrl_real **arg, feasctrl_real **res, int *iw, feasctrl_real *w, int mem);
int main(void) {
    feasctrl_real eta[20], V, a[10], b, w[1];
    const feasctrl_real *arg[1];
    feasctrl_real *res[3];
    int i, iw[1];
    for (i = 0; i < 20; ++i) { float f; if (fread(&f, 4, 1, stdin) != 1) return 1; eta[i] = (feasctrl_real)f; }
    arg[0] = eta; res[0] = &V; res[1] = a; res[2] = &b;
    feasctrl_biped3d_clf(arg, res, iw, w, 0);
    printf("%a\n", (double)V);
    for (i = 0; i < 10; ++i) printf("%a\n", (double)a[i]);
    printf("%a\n", (double)b);
    return 0;
}
"""


def _config(tmp: Path, name: str, lines: list[str]) -> Path:
    inc = tmp / name
    inc.mkdir()
    (inc / "feasctrl_build_config.h").write_text(
        "#ifndef FEASCTRL_BUILD_CONFIG_H\n#define FEASCTRL_BUILD_CONFIG_H\n" + "".join(l + "\n" for l in lines) + "#endif\n")
    return inc


def _cc(tmp: Path, inc: Path, out: Path, *srcs: Path, obj: bool = False) -> Path:
    cmd = ["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wno-unused-parameter", "-O2",
           f"-I{inc}", f"-I{ROOT / 'c_runtime' / 'include'}", *(["-c"] if obj else []), *map(str, srcs), "-o", str(out)]
    if not obj:
        cmd.append("-lm")
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def generated():
    if not CLF.is_file():
        pytest.fail(f"{CLF} missing: make generate ROBOT={ROBOT}", pytrace=False)
    return GEN


def test_every_casadi_function_has_the_switch_and_no_float_locals(generated):
    files = sorted(generated.glob(f"feasctrl_{ROBOT}_casadi_*.c"))
    assert len(files) >= 4
    for f in files:
        text = f.read_text()
        fn = f.stem[len(f"feasctrl_{ROBOT}_casadi_"):]
        assert f"#if defined(FEASCTRL_USE_FLOAT) && defined({double_macro(fn)})" in text, f.name
        # every local of CasADi's function is declared in the switched type
        assert "\n  FEASCTRL_CASADI_W a" in text and "\n  casadi_real a" not in text, f.name


def test_a_function_in_double_gives_the_double_results_rounded_to_float(generated, tmp_path):
    rng = np.random.default_rng(5)
    # eta as the tick sees it: small tracking errors of mixed size (float-representable)
    eta = (rng.standard_normal(NETA) * 10.0 ** rng.uniform(-4, -1, NETA)).astype(np.float32)
    drv = tmp_path / "drv.c"
    drv.write_text(DRIVER)
    builds = {
        "double": [],
        "float": ["#define FEASCTRL_USE_FLOAT 1"],
        "mixed": ["#define FEASCTRL_USE_FLOAT 1", f"#define {double_macro('clf')} 1"],
    }
    out = {}
    for name, lines in builds.items():
        exe = _cc(tmp_path, _config(tmp_path, name, lines), tmp_path / f"{name}.exe", drv, CLF)
        r = subprocess.run([str(exe)], input=struct.pack("<20f", *eta), capture_output=True, check=True)
        out[name] = np.array([float.fromhex(v) for v in r.stdout.decode().split()])
    exact = out["double"].astype(np.float32).astype(float)   # the double function's results, rounded once
    assert np.array_equal(out["mixed"], exact), np.abs(out["mixed"] - exact).max()
    # the plain float build differs (the test can tell the two apart): float arithmetic on the same inputs
    assert not np.array_equal(out["float"], exact)


def test_the_double_build_ignores_the_switch(generated, tmp_path):
    """FEASCTRL_CASADI_DOUBLE_* without FEASCTRL_USE_FLOAT compiles to the same object."""
    objs = []
    for name, lines in (("plain", []), ("switched", [f"#define {double_macro('clf')} 1"])):
        objs.append(_cc(tmp_path, _config(tmp_path, name, lines), tmp_path / f"{name}.o", CLF, obj=True).read_bytes())
    assert objs[0] == objs[1]


@pytest.mark.parametrize("float_,want", [("1", True), ("0", False)])
def test_make_stages_the_switches_in_the_build_config_of_a_float_build_only(tmp_path, float_, want):
    build = tmp_path / "b"
    r = subprocess.run(["make", "--no-print-directory", f"{build}/include/.staged", f"ROBOT={ROBOT}", f"FLOAT={float_}",
                        f"BUILD={build}", "FLOAT_DOUBLE_FNS=clf qcqp_eval", "FLOAT_WIDE_ETA=1"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    cfg = (build / "include" / "feasctrl_build_config.h").read_text()
    lines = {"#define FEASCTRL_CASADI_DOUBLE_CLF 1", "#define FEASCTRL_CASADI_DOUBLE_QCQP_EVAL 1", "#define FEASCTRL_WIDE_ETA 1"}
    assert (lines <= set(cfg.splitlines())) == want, cfg
    assert ("#define FEASCTRL_USE_FLOAT 1" in cfg) == want
