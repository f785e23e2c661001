"""Linking libfeasctrl the usual way (pkg-config, CMake find_package) and the README's C examples.

Each program is compiled against build/<robot>/ as a user would (the tree copied elsewhere for
pkg-config: the .pc file locates it from its own place) and run: a first tick from C alone at
feasctrl_nominal_state() must be FEASCTRL_OK with V ~ 0.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "biped2d"
BUILD = ROOT / "build" / ROBOT
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]

FIRST_TICK = r"""
#include <stdio.h>
#include "feasctrl.h"

static feasctrl_t ctrl;

int main(void) {
    feasctrl_config_t cfg;
    feasctrl_info_t info;
    feasctrl_real x[FEASCTRL_NX], u[FEASCTRL_NU], bad[FEASCTRL_NX] = {0};
    int st, i;
    feasctrl_default_config(&cfg);
    if (feasctrl_init(&ctrl, &cfg) != FEASCTRL_OK) return 2;
    feasctrl_nominal_state(x);
    st = feasctrl_step(&ctrl, 0, x, u, &info);
    printf("robot %s status %d V %.3e width %.6g\n", feasctrl_robot_name(), st, (double)info.V, (double)info.width);
    for (i = 0; i < FEASCTRL_NU; ++i) printf("u %.17g\n", (double)u[i]);
    bad[0] = (feasctrl_real)1e300;   /* an absurd state: an error tick */
    st = feasctrl_step(&ctrl, 0, bad, u, &info);
    printf("error status %d width_is_nan %d\n", st, info.width != info.width);
    return 0;
}
"""


def run(cmd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, **kw)
    assert r.returncode == 0, (cmd, r.stdout[-3000:], r.stderr[-3000:])
    return r


def check_first_tick(out: str) -> None:
    m = re.search(r"^robot (\S+) status (-?\d+) V (\S+) width (\S+)$", out, re.M)
    assert m, out
    assert m.group(1) == ROBOT and int(m.group(2)) == 0, out
    assert float(m.group(3)) < 1e-20 and float(m.group(4)) > 0, out
    assert "error status -5 width_is_nan 1" in out, out


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    """A copy of build/biped2d/'s lib/ and include/ elsewhere: what an install step would leave."""
    assert (BUILD / "lib" / "pkgconfig" / "feasctrl.pc").is_file(), "make build ROBOT=biped2d first"
    dst = tmp_path_factory.mktemp("prefix") / "feasctrl-biped2d"
    for sub in ("lib", "include"):
        shutil.copytree(BUILD / sub, dst / sub, symlinks=True)
    return dst


def test_pkg_config_gives_include_library_and_libm(tree, tmp_path):
    assert shutil.which("pkg-config"), "pkg-config missing: make test installs it (mk/sysdeps.sh)"
    env = {**os.environ, "PKG_CONFIG_PATH": str(tree / "lib" / "pkgconfig")}
    flags = run(["pkg-config", "--cflags", "--libs", "feasctrl"], env=env).stdout.split()
    inc = [f for f in flags if f.startswith("-I")]
    assert len(inc) == 1 and Path(inc[0][2:]).resolve() == (tree / "include").resolve(), flags
    libs = [f for f in flags if f.endswith("libfeasctrl.a")]
    assert len(libs) == 1 and Path(libs[0]).resolve() == (tree / "lib" / "libfeasctrl.a").resolve(), flags
    assert flags[-1] == "-lm", flags
    assert run(["pkg-config", "--modversion", "feasctrl"], env=env).stdout.strip() == "0.1.0"
    src = tmp_path / "first_tick.c"
    src.write_text(FIRST_TICK)
    exe = tmp_path / "first_tick"
    run(["cc", *CFLAGS, str(src), *flags, "-o", str(exe)])
    check_first_tick(run([str(exe)]).stdout)


def test_cmake_find_package_gives_an_imported_target(tmp_path):
    assert shutil.which("cmake"), "cmake missing: make test installs it (mk/sysdeps.sh)"
    src = tmp_path / "src"
    src.mkdir()
    (src / "first_tick.c").write_text(FIRST_TICK)
    (src / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\n"
        "project(first_tick C)\n"
        "find_package(feasctrl 0.1 REQUIRED)\n"
        "if(NOT TARGET feasctrl::feasctrl OR NOT feasctrl_ROBOT STREQUAL \"biped2d\")\n"
        "  message(FATAL_ERROR \"no feasctrl::feasctrl target\")\n"
        "endif()\n"
        "add_executable(first_tick first_tick.c)\n"
        "set_target_properties(first_tick PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)\n"
        "target_compile_options(first_tick PRIVATE -Wall -Wextra -Werror -pedantic)\n"
        "target_link_libraries(first_tick PRIVATE feasctrl::feasctrl)\n"
        "add_executable(first_tick_shared first_tick.c)\n"
        "target_link_libraries(first_tick_shared PRIVATE feasctrl::feasctrl_shared)\n")
    bld = tmp_path / "bld"
    run(["cmake", "-S", str(src), "-B", str(bld), f"-DCMAKE_PREFIX_PATH={BUILD}", "-DCMAKE_BUILD_TYPE=Release"])
    run(["cmake", "--build", str(bld)])
    check_first_tick(run([str(bld / "first_tick")]).stdout)
    check_first_tick(run([str(bld / "first_tick_shared")]).stdout)
    # too new a version is refused
    (src / "CMakeLists.txt").write_text((src / "CMakeLists.txt").read_text().replace("feasctrl 0.1", "feasctrl 0.2"))
    r = subprocess.run(["cmake", "-S", str(src), "-B", str(tmp_path / "bld2"), f"-DCMAKE_PREFIX_PATH={BUILD}"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "feasctrl" in r.stderr


# ---- the README's C examples ------------------------------------------------------------------

PROTOTYPE = re.compile(r"^(void|int) (\w+)\(([^)]*)\);", re.M)


def readme_c_blocks() -> list[str]:
    blocks = re.findall(r"^```c\n(.*?)^```", (ROOT / "README.md").read_text(), re.S | re.M)
    assert len(blocks) >= 3, "README.md has lost its C examples"
    return blocks


def stubs_for(block: str) -> str:
    """Empty definitions of the functions a block declares and does not define (the board's)."""
    out = ['#include "feasctrl.h"']
    for ret, name, params in PROTOTYPE.findall(block):
        if re.search(rf"^\w[\w ]* {name}\([^;]*\)\s*{{", block, re.M):   # defined in the block
            continue
        names = [re.sub(r"\[.*\]", "", p).split()[-1].lstrip("*") for p in params.split(",") if p.strip() != "void"]
        body = "".join(f"(void){n}; " for n in names) + ("return 0; " if ret == "int" else "")
        out.append(f"{ret} {name}({params}) {{ {body}}}")
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("k", range(len(readme_c_blocks())))
def test_readme_c_example_compiles(k, tmp_path):
    block = readme_c_blocks()[k]
    src, stubs = tmp_path / "example.c", tmp_path / "board_stubs.c"
    src.write_text(block)
    stubs.write_text(stubs_for(block))
    flags = [f"-I{BUILD / 'include'}"]
    if "int main(" not in block:
        run(["cc", *CFLAGS, *flags, "-c", str(src), "-o", str(tmp_path / "example.o")])
        return
    exe = tmp_path / "example"
    run(["cc", *CFLAGS, *flags, str(src), str(stubs), str(BUILD / "lib" / "libfeasctrl.a"), "-lm", "-o", str(exe)])
    if "for (;;)" not in block:   # a program that ends: run it (the first tick)
        out = run([str(exe)]).stdout
        assert re.match(rf"^{ROBOT}: status 0 \(ok\), V = \S+, width = \S+ of the torque range", out), out
