"""mk/sysdeps.sh: the system packages of make env/build/demo/test, found, installed (root) or named (others).

The install path itself runs on a fresh machine's first `make test` (as root); here: the check
mode on this machine, and a machine missing tools simulated by a PATH without them, as root
(--check) and as an unprivileged user (setpriv), where `make test` must stop at once with the one
command to run and nothing else must run.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "mk" / "sysdeps.sh"


def sysdeps(*args: str, env=None, prefix=()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, "bash", str(SCRIPT), *args], capture_output=True, text=True, timeout=60,
                          env=env, cwd=ROOT)


def path_without(tmp_path: Path, hidden: set[str]) -> str:
    """A PATH of links to every command of /usr/bin and /bin except those named (a machine without them)."""
    d = tmp_path / "bin"
    d.mkdir(mode=0o755)
    for src in (Path("/usr/local/bin"), Path("/usr/bin"), Path("/bin")):
        if not src.is_dir():
            continue
        for p in src.iterdir():
            name = p.name
            if name in hidden or any(name.startswith(h + "-") for h in hidden) or (d / name).exists():
                continue
            (d / name).symlink_to(p)
    return str(d)


def test_this_machine_has_everything_make_test_needs():
    r = sysdeps("--check", "test")
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and r.stdout == ""


def test_check_mode_names_the_missing_packages_and_one_command(tmp_path):
    env = {**os.environ, "PATH": path_without(tmp_path, {"clang", "qemu-system-arm", "cmake"})}
    r = sysdeps("--check", "test", env=env)
    assert r.returncode == 1, (r.stdout, r.stderr)
    for pkg in ("clang", "qemu-system-arm", "cmake"):
        assert re.search(rf"^  {re.escape(pkg)} ", r.stderr, re.M), r.stderr
    commands = [line.strip() for line in r.stderr.splitlines() if "apt-get install" in line]
    assert len(commands) == 1, r.stderr
    assert commands[0].startswith("apt-get install -y ")   # root: no sudo
    assert set(commands[0].split()[3:]) == {"clang", "qemu-system-arm", "cmake"}, commands
    # the demo needs none of those
    assert sysdeps("--check", "demo", env=env).returncode == 0


def test_unknown_group_is_refused():
    r = sysdeps("nonsense")
    assert r.returncode == 2 and "unknown argument 'nonsense'" in r.stderr


@pytest.fixture
def nobody():
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.fail("the non-root simulation needs root and setpriv (util-linux) to drop to nobody")
    return ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]


def test_not_root_make_test_stops_at_once_with_the_one_command(nobody):
    # a directory nobody can reach (pytest's tmp_path is root's own, mode 0700)
    with tempfile.TemporaryDirectory(prefix="feasctrl-sysdeps-") as tmp:
        os.chmod(tmp, 0o755)
        run_as_nobody(Path(tmp), nobody)


def run_as_nobody(tmp_path: Path, nobody: list[str]) -> None:
    hidden = {"clang"}
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MAKE", "MFLAGS"))}
    env.update(PATH=path_without(tmp_path, hidden), HOME=str(tmp_path), TMPDIR=str(tmp_path))
    r = subprocess.run([*nobody, "make", "--no-print-directory", "-C", str(ROOT), "test"], capture_output=True,
                       text=True, timeout=60, env=env)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    lines = [line for line in r.stderr.splitlines() if "apt-get install" in line]
    assert lines == ["  sudo apt-get install -y clang"], out
    assert "make test: missing system packages:" in r.stderr
    # nothing else ran: no venv, no build, no pytest
    assert "venv" not in r.stdout and "pytest" not in out and "codegen" not in out, out
    assert r.stdout == "", r.stdout


def test_not_root_with_nothing_missing_passes(nobody):
    r = sysdeps("test", prefix=nobody)
    assert r.returncode == 0 and r.stderr == "", r.stderr


def test_make_help_prints_every_target_of_the_readme_table():
    out = subprocess.run(["make", "--no-print-directory", "-C", str(ROOT), "help"], capture_output=True, text=True,
                         timeout=30).stdout
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Make targets"):]
    table = table[:table.index("\n## ", 4)]
    targets = set(re.findall(r"^\| `make (\w[\w-]*)", table, re.M))
    targets |= set(re.findall(r"`make (\w[\w-]*)`", "\n".join(line for line in table.splitlines()
                                                               if line.startswith("|"))))
    assert len(targets) >= 14, targets
    for t in targets:
        assert re.search(rf"make (?:\S+ / )*{re.escape(t)}\b", out), (t, out)
