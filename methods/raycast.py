"""Ray casting with Mitsuba 3 (``mi.Scene.ray_intersect_preliminary`` /
``ray_test``) over the scene's triangles: batched with numpy in and out
(``first_hit``, ``all_hits``, ``occluded``), or as Dr.Jit code for the
kernel layer (``ray_test``: float64 Dr.Jit rays in, an unevaluated mask out,
so that the rays' set-up and the BVH traversal trace into one kernel).

Every ray cast here is counted (``methods.work``: ``rays``), whoever casts
it, so that a method's ray count needs no code of its own; each layer of
``all_hits`` is a ray per ray still active.

Mitsuba works in float32. The triangles are handed over relative to the
centre of their bounding box, so a scene translated far from the origin
keeps the precision of one near it.
"""

from __future__ import annotations

import numpy as np

from .kernels import download, opaque3, upload
from .mitsuba_backend import mitsuba
from .work import count

BATCH = 1 << 21  # rays per Mitsuba call: bounds the JIT's buffers


class RayCaster:
    def __init__(self, triangles: np.ndarray):
        mi = mitsuba()
        tris = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
        self.triangle_count = len(tris)
        flat = tris.reshape(-1, 3)
        self.origin_shift = (flat.max(axis=0) + flat.min(axis=0)) / 2.0
        local = (flat - self.origin_shift).astype(np.float32)
        # largest local coordinate: float32 rounding of the geometry scales with it
        self.extent = float(np.abs(local).max()) if local.size else 0.0
        mesh = mi.Mesh("penumbra_triangles", vertex_count=len(local), face_count=len(tris),
                       has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(local.reshape(-1))
        params["faces"] = mi.UInt32(np.arange(3 * len(tris), dtype=np.uint32))
        params.update()
        self._scene = mi.load_dict({"type": "scene", "triangles": mesh})
        self._mi = mi

    def _rays(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray | None):
        mi = self._mi
        o = np.ascontiguousarray((origins - self.origin_shift).T, dtype=np.float32)
        d = np.ascontiguousarray(directions.T, dtype=np.float32)
        ray = mi.Ray3f(mi.Point3f(o), mi.Vector3f(d))
        if tmax is not None:
            ray.maxt = mi.Float(np.ascontiguousarray(tmax, dtype=np.float32))
        return ray

    def first_hit(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray | None = None):
        """Nearest hit along each ray: ``(t, triangle, u, v)``; a miss has
        ``triangle == -1`` and ``t == inf``. ``(u, v)`` weigh vertices 1 and 2."""
        n = len(directions)
        count(rays=n)
        origins = np.broadcast_to(origins, (n, 3))
        t = np.empty(n)
        prim = np.empty(n, dtype=np.int64)
        uv = np.empty((n, 2))
        for lo in range(0, n, BATCH):
            hi = min(n, lo + BATCH)
            pi = self._scene.ray_intersect_preliminary(
                self._rays(origins[lo:hi], directions[lo:hi], None if tmax is None else tmax[lo:hi]))
            tt = np.asarray(pi.t, dtype=np.float64)
            hit = np.isfinite(tt)
            t[lo:hi] = np.where(hit, tt, np.inf)
            prim[lo:hi] = np.where(hit, np.asarray(pi.prim_index).astype(np.int64), -1)
            uv[lo:hi] = np.asarray(pi.prim_uv, dtype=np.float64).T
        return t, prim, uv[:, 0], uv[:, 1]

    def all_hits(self, origin: np.ndarray, directions: np.ndarray, max_layers: int = 256,
                 restart: float = 1e-5) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Every intersection along each ray from one ``origin``: flat
        ``(ray, t, triangle)`` sorted by ray then t, and the number of layers
        cast. Mitsuba rays have no mint, so each layer restarts just past the
        previous hit, at ``t (1 + restart) + restart * scale``; a triangle hit
        again at once (rounding) is not recorded twice. ``scale`` is the
        magnitude float32 rounds at (the local origin's and the geometry's
        largest coordinate), with no absolute unit in it, so that a scaled
        copy of a scene records the same hits (an absolute ``1 +`` skipped
        surfaces closer than 1e-5 in a scene scaled by 1e-2)."""
        n = len(directions)
        scale = max(float(np.abs(origin - self.origin_shift).max()), self.extent) or 1.0
        active = np.arange(n)
        t_done = np.zeros(n)
        last = np.full(n, -1, dtype=np.int64)
        rays, ts, tris = [], [], []
        layers = 0
        while active.size and layers < max_layers:
            start = origin[None, :] + directions[active] * t_done[active, None]
            t, tri, _, _ = self.first_hit(start, directions[active])
            hit = tri >= 0
            active, t, tri = active[hit], t[hit], tri[hit]
            t_abs = t_done[active] + t
            fresh = tri != last[active]
            rays.append(active[fresh])
            ts.append(t_abs[fresh])
            tris.append(tri[fresh])
            last[active] = tri
            t_done[active] = t_abs * (1.0 + restart) + restart * scale
            layers += 1
        if rays:
            ray, t, tri = np.concatenate(rays), np.concatenate(ts), np.concatenate(tris)
        else:
            ray, t, tri = np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
        order = np.lexsort((t, ray))
        return ray[order], t[order], tri[order], layers

    def ray_test(self, origin, direction, tmax):
        """Dr.Jit, not evaluated: whether anything is hit along each ray
        before ``tmax``. ``origin`` and ``direction`` are world-space
        ``Vector3d``, ``tmax`` a ``Float64``; the origin is taken relative to
        the geometry's centre in float64, then everything is rounded to
        Mitsuba's float32 rays. Counts one ray a lane."""
        mi = self._mi
        import drjit as dr

        count(rays=dr.width(tmax))
        ray = mi.Ray3f(mi.Point3f(origin - opaque3(self.origin_shift)), mi.Vector3f(direction))
        ray.maxt = mi.Float(tmax)
        return self._scene.ray_test(ray)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tmax: np.ndarray) -> np.ndarray:
        """Whether anything is hit along each ray before ``tmax`` (numpy in and out)."""
        n = len(directions)
        origins = np.broadcast_to(origins, (n, 3))
        out = np.empty(n, dtype=bool)
        for lo in range(0, n, BATCH):
            hi = min(n, lo + BATCH)
            out[lo:hi] = download(self.ray_test(upload(origins[lo:hi], "v3"), upload(directions[lo:hi], "v3"),
                                                upload(tmax[lo:hi])))
        return out
