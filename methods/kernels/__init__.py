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
- ``polygon_specular``: Tanaka-Takahashi's Phong term of a polygon light
  (pieces about the mirror vector, Chebyshev-fitted), one lane a point;
- ``polygon_points``: a polygon light as N point lights, one lane a point;
- ``depth_maps``: the light-aligned depth maps (first-hit casts through
  ``scene.ray_intersect_preliminary``) and their lookups: the depth test,
  PCF's filter, PCSS's blocker search and filter.

Precision: geometry the rays need is formed in float64 (``Float64``,
``Vector3d``) and rounded to float32 only where Mitsuba's rays take it, the
same rounding the numpy code had; the shading runs in float64 throughout
(``../shared/NUMERICS.md``: the Phong power ``cos^n`` as ``exp(n log cos)``).

Scene-dependent constants enter the kernels as opaque values
(``opaque``), not literals; inputs go in aligned and vectors a component at
a time (``upload``, ``download``), and scatter-reduced sums into arrays of
a power-of-two length (``reduction_size``): so one compiled kernel serves
every scene and image size (``tests/test_kernel_reuse.py``); Dr.Jit keeps
compiled kernels in its kernel cache (``~/.drjit``, README "Kernels").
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


def reduction_size(n: int) -> int:
    """The length to give an array of ``n`` sums that a kernel
    ``dr.scatter_reduce`` adds into: on the LLVM back end Dr.Jit reduces into
    a target of at most ``dr.expand_threshold()`` entries by expanding it to
    one copy per thread (``ReduceMode.Expand``) and bakes the target's length
    into the kernel as a literal (``thread_id * length + index``), so a
    target of exactly ``n`` compiles the kernel anew for every point count.
    Rounded up to a power of two (capped at the threshold, past which Dr.Jit
    does not expand and nothing is baked), one compiled kernel serves every
    ``n`` up to it; the extra entries stay 0 and are never read. The same
    reduction, so the same sums to the bit (README "Kernels")."""
    _, dr = backend()
    threshold = int(dr.expand_threshold())
    if n > threshold:
        return n
    return min(1 << max(0, int(n) - 1).bit_length(), threshold)


# Dr.Jit's LLVM back end maps a numpy array's memory without a copy and compiles
# a kernel's loads from it as aligned or not by where that memory starts
# (``align 64`` vs ``align 1`` in the kernel's IR), so the same kernel compiled
# again whenever an input landed elsewhere (numpy aligns to 16 bytes). Every
# upload starts on an ALIGN-byte boundary (more than any vector width's loads
# need), so one kernel serves every call.
ALIGN = 256

_KINDS = {"f64": ("Float64", np.float64), "f32": ("Float32", np.float32), "u32": ("UInt32", np.uint32),
          "i32": ("Int32", np.int32), "bool": ("Bool", bool)}


def aligned(array, dtype) -> np.ndarray:
    """``array`` flattened in C order as ``dtype``, starting on an
    ``ALIGN``-byte boundary: the array itself where it already is one, else
    a copy (the values are the same: ``np.asarray``'s cast)."""
    a = np.asarray(array, dtype=dtype).reshape(-1)
    if a.flags.c_contiguous and a.ctypes.data % ALIGN == 0:
        return a
    buf = np.empty(a.nbytes + ALIGN, dtype=np.uint8)
    start = -buf.ctypes.data % ALIGN
    out = buf[start:start + a.nbytes].view(a.dtype)
    out[...] = a
    return out


def upload(array: np.ndarray, kind: str = "f64"):
    """A numpy array into Dr.Jit: ``[n, 3]`` float64 as ``Vector3d``
    (``v3``), ``[n]`` (or any shape, flattened in C order) as ``Float64``
    (``f64``), ``Float32`` (``f32``), ``UInt32`` (``u32``), ``Int32``
    (``i32``) or ``Bool`` (``bool``); the memory ``aligned``."""
    mi, _ = backend()
    a = np.asarray(array)
    if kind == "v3":
        # one array a component: a Vector3d built from a [3, n] array would be three
        # unevaluated gathers from one buffer at offsets 0, n and 2n, literals that make
        # every kernel reading it one of its own for each n
        a = a.reshape(-1, 3)
        return mi.Vector3d(*(mi.Float64(aligned(a[:, k], np.float64)) for k in range(3)))
    cls, dtype = _KINDS[kind]
    return getattr(mi, cls)(aligned(a, dtype))


def download(value) -> np.ndarray:
    """A Dr.Jit array as numpy (a 3-vector as ``[n, 3]``). A vector comes
    out a component at a time: ``np.asarray`` of the vector itself packs the
    components in a kernel of its own with ``n`` and ``2 n`` baked in as
    literals (compiled again for every ``n``)."""
    _, dr = backend()
    if dr.depth_v(value) > 1:
        return np.stack([np.asarray(value[k]) for k in range(len(value))], axis=1)
    return np.asarray(value)


def block_samples(points: int, samples: int, lanes: int = LANES) -> int:
    """Light samples per block so that points x block stays within ``lanes``."""
    return max(1, min(samples, lanes // max(1, points)))
