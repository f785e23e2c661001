"""libFuzzer on feasctrl_init / feasctrl_step (fuzz/fuzz_step.c): a short fixed-count run, the regression inputs.

* a fixed-count, fixed-seed run from the seeds (make fuzz-runs): no invariant
  violated, no sanitizer report; its executions and coverage are printed;
* every input under fuzz/regressions/ and every seed replayed once (make fuzz-regress);
* a negative control: the harness built with a false invariant ("no tick
  returns FEASCTRL_WARN_TORQUE_CLAMPED", which no seed reaches) must be broken
  by the fuzzer within the same kind of run, and the crash input it writes
  must reproduce the violation.

clang with libFuzzer and the sanitizer runtimes is required (a failure, not a skip, without it).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "c"))
import pyhelpers as H  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "biped2d"
FUZZ_BUILD = ROOT / "build" / f"{ROBOT}-fuzz"
RUNS = 8000
SEED = 1
# The self-test stops at its first crash; the cap only bounds a run that never finds it. Measured
# 2026-12-20: found after 7,159-7,761 inputs (seeds 1-4) on the anytime build, too near 8000 to share RUNS.
SELFTEST_RUNS = 40000
# The edges the fixed run reaches (measured: cov 1290 at 8000 runs, the harness alone has
# about 150): far below this, the library's coverage no longer reaches libFuzzer.
COV_FLOOR = 900


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "driver_data.txt"
    H.load_module("driver_data").write(ROBOT, path)
    return path


def make(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return H.make(ROBOT, *args, timeout=timeout)


@pytest.fixture(scope="module")
def built(data):
    if shutil.which("clang") is None:
        pytest.fail("'clang' is not installed: the fuzz tests need clang and libclang-rt-14-dev "
                    "(Debian: apt-get install -y clang libclang-rt-14-dev; .ci/run must install them)")
    r = make("fuzz-build", f"DRIVER_DATA={data}")
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    return data


def final_stats(out: str) -> dict:
    done = re.findall(r"^#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\d+)/(\S+)\s.*exec/s: (\d+)", out, re.M)
    assert done, out[-3000:]
    runs, cov, ft, corp, size, eps = done[-1]
    stats = dict(runs=int(runs), cov=int(cov), ft=int(ft), corpus=int(corp), corpus_size=size, exec_s=int(eps))
    m = re.search(r"stat::number_of_executed_units: (\d+)", out)
    stats["executed"] = int(m.group(1)) if m else None
    return stats


def test_fixed_count_fuzz_run(built):
    r = make("fuzz-runs", f"DRIVER_DATA={built}", f"FUZZ_RUNS={RUNS}", f"FUZZ_SEED={SEED}")
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-5000:]
    assert "invariant violated" not in out and "ERROR: AddressSanitizer" not in out and "runtime error:" not in out
    s = final_stats(out)
    print(f"fuzz: {s}")
    assert s["executed"] == RUNS
    assert s["cov"] >= COV_FLOOR, s


def test_regression_inputs_replay(built):
    inputs = sorted(p for p in (ROOT / "fuzz" / "regressions").iterdir() if p.is_file() and p.suffix != ".md")
    seeds = sorted((FUZZ_BUILD / "seeds").iterdir())
    assert seeds
    r = make("fuzz-regress", f"DRIVER_DATA={built}")
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-5000:]
    ran = re.findall(r"^Executed (\S+) in", out, re.M)
    assert len(ran) == len(inputs) + len(seeds), (len(ran), inputs)


def test_the_fuzzer_breaks_a_false_invariant(built, tmp_path):
    corpus, art = tmp_path / "corpus", tmp_path / "artifacts"
    corpus.mkdir()
    art.mkdir()
    env = {"FEASCTRL_FUZZ_DATA": str(built), "PATH": "/usr/bin:/bin"}
    cmd = [str(FUZZ_BUILD / "bin" / "fuzz_step_selftest"), str(corpus), str(FUZZ_BUILD / "seeds"),
           f"-runs={SELFTEST_RUNS}", f"-seed={SEED}", "-max_len=256", f"-artifact_prefix={art}/"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out[-3000:]
    assert "invariant violated: selftest: status 5" in out, out[-3000:]
    assert "INITED" in out, "the seeds alone must not break it: the fuzzer has to find the input"
    crashes = list(art.glob("crash-*"))
    assert len(crashes) == 1
    again = subprocess.run([cmd[0], str(crashes[0])], capture_output=True, text=True, timeout=60, env=env)
    assert again.returncode != 0 and "selftest: status 5" in again.stdout + again.stderr


# Known library bugs: one input each in fuzz/regressions/known-bugs/, replayed against the harness
# built with FUZZ_CHECK_KNOWN_BUGS, which must report the violation (xfail strict: once the bug is
# fixed the test fails; move the input to fuzz/regressions/ and drop its entry here).
# None at present: B6 and B7's inputs are ordinary regressions now.
KNOWN_BUG_INPUTS: dict[str, str] = {}


def test_every_known_bug_input_is_listed():
    d = ROOT / "fuzz" / "regressions" / "known-bugs"
    names = {p.name for p in d.iterdir() if not p.name.startswith(".")} if d.is_dir() else set()
    assert names == set(KNOWN_BUG_INPUTS)


# With a known bug listed above, add a strict-xfail test that replays its input
# through $(FUZZ_BUILD)/bin/fuzz_step_known_bugs (mk/fuzz.mk) and expects the
# violation; none is listed, so there is nothing to replay.
