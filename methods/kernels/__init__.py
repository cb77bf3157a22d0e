"""The kernel layer: hot stages as Dr.Jit code on the Mitsuba variant in use
(``methods.mitsuba_backend``: ``llvm_ad_rgb`` on a CPU, ``cuda_ad_rgb`` on
a GPU; the same code runs on both).

numpy stays at the boundary: G-buffer arrays go in (``upload``), output
arrays come out (``download``); everything between is traced into Dr.Jit
kernels and evaluated once per block of lanes (``dr.eval``). One module per
kernel:

- ``shadow_rays``: shadow rays from G-buffer points to light points through
  Mitsuba's ``scene.ray_test`` on the scene's BVH (``methods.raycast``);
- ``point_shading``: the shared shading over point samples (point lights
  with per-point visibility);
- ``segment_shading``: the shared shading over visible light segments;
- ``clipping``: exact clipping's cull, pair tests and union, one lane a point;
- ``tanaka_takahashi``: the Tanaka-Takahashi buffer's section lookup, five
  bounding-volume tests and pair tests, one lane a point (the clipping's
  pair test and union);
- ``view_interpolation``: view interpolation's morph (end maps warped to
  every position, z-buffered);
- ``multilayer_view_interpolation``: every layer of both end maps warped
  (``view_interpolation``'s warp) and the nearest kept;
- ``psm``: the polygonal shadow map's multi-level maps and its Steps 2-4;
- ``depth_maps``: the light-aligned depth maps (first-hit casts through
  ``scene.ray_intersect_preliminary``) and their lookups: the depth test,
  PCF's filter, PCSS's blocker search and filter.

Precision: geometry the rays need is formed in float64 (``Float64``,
``Vector3d``) and rounded to float32 only where Mitsuba's rays take it, the
same rounding the numpy code had; the shading runs in float64 throughout
(``../shared/NUMERICS.md``: the Phong power ``cos^n`` as ``exp(n log cos)``).

Scene-dependent constants enter the kernels as opaque values
(``opaque``), not literals, so one compiled kernel serves every scene and
image size; Dr.Jit keeps compiled kernels in its kernel cache
(``~/.drjit``, README "Kernels").
"""

from __future__ import annotations

import numpy as np

from ..mitsuba_backend import mitsuba

# Lanes per evaluation: bounds the memory of one block (a few tens of bytes a lane).
LANES = 1 << 21


def backend():
    """``(mi, dr)``: Mitsuba with the suite's variant set, and Dr.Jit."""
    mi = mitsuba()
    import drjit as dr

    return mi, dr


def opaque(value, kind: str = "f64"):
    """A scalar as an opaque Dr.Jit value (a kernel parameter, not a literal
    baked into the kernel): ``f64`` (``Float64``) or ``u32`` (``UInt32``)."""
    mi, dr = backend()
    cls = {"f64": mi.Float64, "u32": mi.UInt32}[kind]
    return dr.opaque(cls, value)


def opaque3(vector: np.ndarray):
    """A 3-vector as an opaque ``Vector3d``."""
    mi, dr = backend()
    return mi.Vector3d(*(dr.opaque(mi.Float64, float(c)) for c in np.asarray(vector, dtype=np.float64)))


def upload(array: np.ndarray, kind: str = "f64"):
    """A numpy array into Dr.Jit: ``[n, 3]`` float64 as ``Vector3d``, ``[n]``
    (or any shape, flattened in C order) as ``Float64``, ``UInt32`` or ``Bool``."""
    mi, _ = backend()
    a = np.asarray(array)
    if kind == "v3":
        return mi.Vector3d(np.ascontiguousarray(a.reshape(-1, 3).T, dtype=np.float64))
    cls, dtype = {"f64": (mi.Float64, np.float64), "u32": (mi.UInt32, np.uint32), "bool": (mi.Bool, bool)}[kind]
    return cls(np.ascontiguousarray(a.reshape(-1), dtype=dtype))


def download(value) -> np.ndarray:
    """A Dr.Jit array as numpy (a 3-vector as ``[n, 3]``)."""
    a = np.asarray(value)
    return a.T.copy() if a.ndim == 2 else a


def block_samples(points: int, samples: int, lanes: int = LANES) -> int:
    """Light samples per block so that points x block stays within ``lanes``."""
    return max(1, min(samples, lanes // max(1, points)))
