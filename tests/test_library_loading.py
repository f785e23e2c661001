"""sim_harness.library: one build per robot and process, because two builds of a robot share a soname."""
import pytest

from sim_harness.library import load_library


def test_a_second_build_of_a_loaded_robot_is_refused(tmp_path):
    """Before the check, loading another build of a robot already loaded in the process returned a cffi module the
    dynamic loader had bound to the first build's shared object (the same soname, libfeasctrl-<robot>.so.0): the
    second build's calls ran the first's code, silently (measured 2026-12-21: three variants of biped2d_flat with
    different torque_rate_weight gave the main build's closed loops to the last digit)."""
    lib = load_library("biped2d")
    with pytest.raises(RuntimeError, match="soname"):
        load_library("biped2d", build=tmp_path)
    assert load_library("biped2d") is lib          # the build already loaded is still served
