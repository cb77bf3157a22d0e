"""Visibility of light points, shared by the sampled methods: Mitsuba shadow
rays from the G-buffer points to points on the light (the Dr.Jit kernel
``methods.kernels.shadow_rays``), and depth-map tests
against one map per light position (``methods.kernels.depth_maps``) with a
shadow ray where a point falls outside a map."""

from __future__ import annotations

import numpy as np

from .interface import Context
from .kernels import depth_maps, shadow_rays
from .kernels.shadow_rays import LitMask

# Shadow rays start this far off the surface along its normal, times the
# largest coordinate Mitsuba sees (its own spawn_ray uses 1 + max |p|; the
# caster works relative to the scene's centre and the offset is relative to
# the scene's extent, so translated and scaled copies get the same image),
# and stop as far short of the light: float32 geometry would otherwise
# shadow itself.
RAY_OFFSET = 1e-5


def shadow_ray_mask(ctx: Context, t: np.ndarray) -> LitMask:
    """Whether the light point at ``t`` (``[N]`` or ``[P, N]``) is
    unoccluded from each G-buffer point, left on the device as a
    ``LitMask`` (``methods.kernels.shadow_rays``) for the shading kernel."""
    gb, light = ctx.gbuffer, ctx.scene.light
    eps = RAY_OFFSET * max(ctx.caster.extent, 1e-30)
    return shadow_rays.shadow_ray_visibility(ctx.caster, gb.position, gb.normal, light.end0, light.end1,
                                             np.asarray(t, dtype=np.float64), eps)


def shadow_ray_visibility(ctx: Context, t: np.ndarray) -> np.ndarray:
    """``lit [P, N]``: whether the light point at ``t`` (``[N]`` or ``[P, N]``)
    is unoccluded from each G-buffer point."""
    return shadow_ray_mask(ctx, t).numpy()


def map_visibility(ctx: Context, frame, maps, positions: np.ndarray, bias,
                   ids=None) -> tuple[np.ndarray, int]:
    """``lit [P, N]`` from one depth map per light position (``maps[k]`` at
    ``positions[k]``); points outside a map get a shadow ray to that position
    instead (``bias``: a ``shadow_maps.DepthBias``, or a number: the slope
    rule). Returns ``lit`` and the number of points that needed a ray.
    With ``ids[k]``, the triangle per cell of ``maps[k]`` (``self_test =
    id``), a point's own triangle never shadows it. The depth tests are one
    Dr.Jit kernel over points x maps (``kernels.depth_maps.map_visibility``)."""
    gb = ctx.gbuffer
    lit, inside = depth_maps.map_visibility(frame, maps, positions, gb.position, gb.normal, bias,
                                            None if ids is None else np.asarray(ids), gb.triangle)
    outside = ~inside
    fallback = np.nonzero(outside.any(axis=1))[0]
    if fallback.size:
        sub = Context(ctx.scene, gb.subset(fallback), ctx.caster, ctx.recorder)
        rays = shadow_ray_visibility(sub, np.asarray(positions))
        lit[fallback] = np.where(outside[fallback], rays, lit[fallback])
    return lit, int(fallback.size)
