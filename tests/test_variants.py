"""Every method test on every Mitsuba variant that loads on this machine
(issue 22: ``PENUMBRA_MI_VARIANT`` selects the back end of every method and
the truth). The suite itself runs on the variant in use
(``PENUMBRA_MI_VARIANT``, default ``llvm_ad_rgb``); for each other
supported variant this test first probes, in a child process, whether it
loads and runs a kernel, and if so runs the method tests there, in a child
process with that variant (Mitsuba's variant is per process). A variant
that does not load (``cuda_ad_rgb`` without an NVIDIA GPU) is a skip that
names why, never a pass."""

import os
import subprocess
import sys

import pytest

from methods.mitsuba_backend import SUPPORTED_VARIANTS, variant
from infra.paths import REPO_ROOT

METHOD_TESTS = ("test_kernels.py", "test_shading.py", "test_clipping.py", "test_clipping_in_plane.py",
                "test_exact_method.py", "test_light_buffer.py", "test_point_sampling.py", "test_pcf_kernel.py",
                "test_pcss.py", "test_pcf_view_interpolation.py", "test_polygonal_shadow_map.py",
                "test_path_traced.py", "test_self_test.py", "test_vi_kernel.py", "test_tanaka_takahashi.py")
NESTED = "PENUMBRA_VARIANT_SWEEP"  # set in the child: no sweep inside a sweep

PROBE = ("import mitsuba as mi, drjit as dr, numpy as np, sys; mi.set_variant(sys.argv[1]); "
         "x = dr.arange(mi.Float, 8) * dr.opaque(mi.Float, 2.0); dr.eval(x); "
         "assert np.asarray(x).sum() == 56.0")


def loads(name: str) -> tuple[bool, str]:
    """Whether ``name`` loads and runs a kernel here, and the error if not."""
    done = subprocess.run([sys.executable, "-c", PROBE, name], capture_output=True, text=True, timeout=300)
    lines = (done.stderr or done.stdout).strip().splitlines()
    return done.returncode == 0, lines[-1] if lines else f"exit {done.returncode}"


def test_every_method_file_named_here_exists():
    missing = [f for f in METHOD_TESTS if not (REPO_ROOT / "tests" / f).exists()]
    assert not missing, missing


@pytest.mark.parametrize("other", [v for v in SUPPORTED_VARIANTS if v != variant()])
def test_the_method_tests_pass_on_every_other_variant_that_loads(other):
    if os.environ.get(NESTED):
        pytest.skip("inside a variant sweep already")
    ok, why = loads(other)
    if not ok:
        pytest.skip(f"{other} does not load on this machine: {why}")
    env = {**os.environ, "PENUMBRA_MI_VARIANT": other, NESTED: "1"}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-m", "not slow", "-p", "no:cacheprovider",
                           *[str(REPO_ROOT / "tests" / f) for f in METHOD_TESTS]],
                          cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=3600)
    assert done.returncode == 0, f"method tests on {other}:\n" + done.stdout[-4000:] + done.stderr[-2000:]


def test_the_variant_in_use_loads():
    ok, why = loads(variant())
    assert ok, why
