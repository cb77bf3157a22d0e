"""Kernel: shadow rays from G-buffer points to points on the light, through
Mitsuba's ``scene.ray_test`` on the scene's BVH (``RayCaster.ray_test``).

Lanes are points x light samples, ``lane = p * block + j``, in blocks of
light samples sized to ``LANES``; each block is one Dr.Jit kernel (the
rays' set-up in float64, the float32 rounding, the BVH traversal and the
scatter of the result into one ``[P x N]`` mask), evaluated once.

The rays are those of the numpy code this replaced, to the bit: the origin
``x + n eps`` off the surface, the direction ``d / |d|`` and the length
``max(|d| - eps, 0)`` in float64 (``|d| = sqrt((dx dx + dy dy) + dz dz)``,
no fused multiply-adds), rounded to float32 relative to the geometry's
centre."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import LANES, backend, block_samples, download, opaque, opaque3, upload


@dataclass
class LitMask:
    """Visibility of N light points from P points, on the device: a Dr.Jit
    ``Bool`` of ``P * N`` lanes, point-major (``p * N + k``)."""

    mask: object
    points: int
    samples: int

    @property
    def nbytes(self) -> int:
        return self.points * self.samples  # one byte a lane, as numpy's bool

    def numpy(self) -> np.ndarray:
        """``lit [P, N]``."""
        return download(self.mask).reshape(self.points, self.samples)


def lane_indices(points: int, block: int, k0: int):
    """``(p, k)`` of the lanes of one block of ``block`` samples from sample
    ``k0``: ``lane = p * block + (k - k0)``. ``block`` and ``k0`` are
    opaque, so every block and image size shares one kernel."""
    mi, dr = backend()
    lane = dr.arange(mi.UInt32, points * block)
    b = opaque(block, "u32")
    p = lane // b
    return p, lane - p * b + opaque(k0, "u32")


def sample_parameter(t: np.ndarray, t_dr, p, k, samples: int):
    """The light parameter of each lane: ``t[k]`` (shared) or ``t[p, k]``."""
    mi, dr = backend()
    index = k if t.ndim == 1 else p * opaque(samples, "u32") + k
    return dr.gather(mi.Float64, t_dr, index)


def check_lanes(points: int, samples: int) -> None:
    if points * samples >= 1 << 32:
        raise ValueError(f"{points} points x {samples} light samples exceed Dr.Jit's 32-bit lane index")


def shadow_ray_visibility(caster, position: np.ndarray, normal: np.ndarray, end0: np.ndarray,
                          end1: np.ndarray, t: np.ndarray, eps: float) -> LitMask:
    """Whether the light point ``end0 + t (end1 - end0)`` (``t`` of shape
    ``[N]``, or ``[P, N]`` per point) is unoccluded from each point, the
    ray starting ``eps`` off the surface along ``normal`` and stopping
    ``eps`` short of the light."""
    mi, dr = backend()
    points, samples = len(position), t.shape[-1]
    check_lanes(points, samples)
    lit = dr.zeros(mi.Bool, points * samples)
    if points == 0:
        return LitMask(lit, points, samples)
    eps_dr = opaque(eps)
    origin = upload(position, "v3") + upload(normal, "v3") * eps_dr
    t_dr = upload(t)
    e0, span = opaque3(end0), opaque3(np.asarray(end1, np.float64) - np.asarray(end0, np.float64))
    dr.eval(origin, t_dr)
    block = block_samples(points, samples, LANES)
    for k0 in range(0, samples, block):
        b = min(block, samples - k0)
        p, k = lane_indices(points, b, k0)
        o = dr.gather(mi.Vector3d, origin, p)
        d = e0 + sample_parameter(t, t_dr, p, k, samples) * span - o
        dist = dr.sqrt(d.x * d.x + d.y * d.y + d.z * d.z)
        occluded = caster.ray_test(o, d / dist, dr.maximum(dist - eps_dr, 0.0))
        dr.scatter(lit, ~occluded, p * opaque(samples, "u32") + k)
        dr.eval(lit)
    dr.sync_thread()  # Dr.Jit launches asynchronously: the caller's stage time must hold the kernels
    return LitMask(lit, points, samples)
