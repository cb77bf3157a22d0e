"""Kernels compiled once, not once per cell (issue 22 item 4): a method run
on a second scene at another image size launches only kernels it already
launched on the first, by Dr.Jit's kernel history (the hash of each
kernel's code, ``methods.jit``). Before the fixes it did not: the point
count was baked into the shading kernels (``kernels.reduction_size``), a
Vector3d uploaded from a [3, n] array carried n and 2n as literals and the
loads' alignment followed numpy's allocation (``kernels.upload``,
``kernels.download``)."""

from pathlib import Path

import numpy as np
import pytest

from methods.kernels import ALIGN, aligned, backend, download, reduction_size, upload
from methods.run import prepare, run_method
from methods.scene_file import load_scene

SCENES = Path(__file__).resolve().parent.parent / "scenes"

# two cells alike in what rightly changes a kernel's code (both scenes have
# several materials, some glossy, and their point counts share a power of
# two, kernels.reduction_size) and unlike in everything that must not: the
# scene (geometry, light, materials' values), the image size and the point
# count (asserted below)
FIRST, SECOND = ("fig18b", 56), ("fig18a", 60)

METHODS = {
    "exact": {},
    "light_buffer": {"sectors": 36},
    "tanaka_takahashi_buffer": {"sectors": 36},
    "point_sampling": {"points": 16},
    "point_shadow_maps": {"points": 8, "resolution": 64},
    "pcf": {"resolution": 64},
    "pcss": {"resolution": 64},
    "view_interpolation": {"resolution": 64, "views": 4},
    "polygonal_shadow_map": {"resolution": 64},
}


def _prepared(name: str, size: int):
    return prepare(load_scene(SCENES / f"{name}.toml").with_resolution(size, size))


def _launched(method: str, prepared, params: dict) -> set:
    """The hashes of the JIT kernels one run of the method launches."""
    _, dr = backend()
    before = dr.flag(dr.JitFlag.KernelHistory)
    dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        result = run_method(method, prepared, params)
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, before)
    assert result.reason is None, result.reason
    return {str(e["hash"]) for e in history if e.get("type") == dr.KernelType.JIT}


@pytest.fixture(scope="module")
def cells():
    first, second = _prepared(*FIRST), _prepared(*SECOND)
    p1, p2 = first.gbuffer.count, second.gbuffer.count
    assert p1 != p2 and reduction_size(p1) == reduction_size(p2)
    return first, second


@pytest.mark.parametrize("method", sorted(METHODS))
def test_second_cell_compiles_no_new_kernel(cells, method):
    first, second = cells
    seen = _launched(method, first, METHODS[method])
    again = _launched(method, second, METHODS[method])
    assert seen and again
    assert again <= seen, f"{method}: {len(again - seen)} of {len(again)} kernels new on the second cell"


def test_upload_is_aligned_and_exact():
    rng = np.random.default_rng(3)
    a = rng.normal(size=1001)
    for offset in range(4):  # numpy views starting 0, 8, 16, 24 bytes past an allocation
        view = a[offset:offset + 997]
        out = aligned(view, np.float64)
        assert out.ctypes.data % ALIGN == 0 and np.array_equal(out, view)
        assert np.array_equal(download(upload(view)), view)
    ids = np.array([-1, 0, 7, 2 ** 31 - 1], dtype=np.int64)
    assert np.array_equal(download(upload(ids, "i32")), ids)
    v = rng.normal(size=(37, 3))
    assert np.array_equal(download(upload(v, "v3")), v)


def test_reduction_size():
    _, dr = backend()
    threshold = int(dr.expand_threshold())
    for n in (1, 2, 3, 1000, 4096, 4097, 65535):
        size = reduction_size(n)
        assert size >= n and size & (size - 1) == 0 and size < 2 * n + 1
    assert reduction_size(threshold) == threshold
    assert reduction_size(threshold + 1) == threshold + 1  # not expanded by Dr.Jit: nothing baked
    assert reduction_size(threshold // 2 + 1) == min(threshold, 1 << (threshold // 2).bit_length())


@pytest.mark.parametrize("scene", [FIRST, ("polygon/fig04", 40)], ids=["line", "polygon"])
def test_the_path_tracer_runs_one_kernel_set_for_every_spp(scene):
    """The truth's lane layout (samples a pixel, the chunk's first pixel, the strata and the lobe strategy's
    shares; a polygon light's strata grid and lattice) enters its kernels as parameters
    (``reference.truth``, ``reference.polygon_truth``): path_traced at 16 and 64 spp launches only the
    kernels it launched at 4 spp (each spp compiled its own before)."""
    first = _prepared(*scene)
    seen = _launched("path_traced", first, {"spp": 4})
    for spp in (16, 64):
        again = _launched("path_traced", first, {"spp": spp})
        assert again and again <= seen, f"spp={spp}: {len(again - seen)} of {len(again)} kernels new"
