"""Kernel: the Tanaka-Takahashi cylindrical buffer's render
(``methods.algorithms.tanaka_takahashi_buffer``; its docstring gives the
sections, the pieces and the five bounding-volume tests).

One lane a point. The lane computes its point's cylindrical coordinates
about the light's axis (the angle theta, the distance h to the line, the
coordinate t along it, the angles a0 and a1 at the light's ends and psi at
its centre), finds its section (sector of theta, band of psi) and runs a
symbolic loop (``dr.while_loop``) over that section's list of pieces. Each
piece carries its cylindrical bounds (``Pieces``); the five tests compare
them with the point's coordinates, and a piece that passes all five sends
its parent triangle to the exact pair test (``methods.kernels.clipping.
occluded_interval``, the clipping kernel's, in ``dr.if_stmt`` so that a SIMD
packet with no survivor skips it) and an occluding interval to the clipping
kernel's hit buffer; the union is the clipping kernel's ``union_complement``.

The lane counts, per point, the pieces listed, the pieces each test rejects
(the first test that rejects) and the pair tests (the survivors). Points
within ``H_EPS`` of the light's line (``near``, the clipping's on-line
limit, whose crossings are not inside the point's light triangle) skip the
five tests: their section's list is still conservative for them.

Float64 throughout; scene numbers are opaque (one compiled kernel for every
scene and every sector and band count)."""

from __future__ import annotations

import numpy as np

from . import backend, download, opaque, opaque3, upload
from .clipping import HitBuffer, LightFrame, _dot, _hint, occluded_interval

TESTS = ("half_plane", "radius", "slab", "flap0", "flap1")


class Pieces:
    """The buffer on the device: the section lists (``offsets`` over
    ``S * B`` sections, ``ids`` into the pieces) and, per piece, its parent
    triangle and cylindrical bounds; the parents' vertices and in-plane mask."""

    def __init__(self, triangles: np.ndarray, can_hide: np.ndarray, offsets: np.ndarray, ids: np.ndarray,
                 bounds: dict):
        mi, dr = backend()
        self.v = [upload(triangles[:, i], "v3") for i in range(3)]
        self.can_hide = upload(can_hide, "bool")
        self.offsets = upload(offsets, "u32")
        self.ids = upload(ids, "u32")
        self.parent = upload(bounds["parent"], "u32")
        self.bounds = {k: upload(bounds[k]) for k in ("theta_lo", "theta_span", "rho_min", "t_min", "t_max",
                                                      "a0_min", "a1_max")}
        dr.eval(*self.v, self.can_hide, self.offsets, self.ids, self.parent, *self.bounds.values())
        self.longest = int(np.diff(offsets).max()) if len(offsets) > 1 else 0


class Axis:
    """The buffer's frame and section counts as opaque values."""

    def __init__(self, e1: np.ndarray, e2: np.ndarray, sectors: int, bands: int):
        self.e1, self.e2 = opaque3(e1), opaque3(e2)
        self.sectors, self.bands = opaque(sectors, "u32"), opaque(bands, "u32")
        self.sector_width = opaque(2 * np.pi / sectors)
        self.band_width = opaque(np.pi / bands)
        self.sectors_m1, self.bands_m1 = opaque(sectors - 1, "u32"), opaque(bands - 1, "u32")


def point_coordinates(mi, dr, lf: LightFrame, ax: Axis, xp):
    """theta in [0, 2 pi), t along the axis from end0, h, and the section
    (sector, band) of the points ``xp``."""
    rel = xp - lf.e0
    theta = dr.atan2(_dot(rel, ax.e2), _dot(rel, ax.e1))
    theta = dr.select(theta < 0.0, theta + 2.0 * np.pi, theta)
    t = _dot(rel, lf.u)
    w = rel - t * lf.u
    h = dr.sqrt(_dot(w, w))
    psi = dr.atan2(h, t - 0.5 * lf.length)
    sector = dr.minimum(mi.UInt32(theta / ax.sector_width), ax.sectors_m1)
    band = dr.minimum(mi.UInt32(psi / ax.band_width), ax.bands_m1)
    return theta, t, h, sector, band


def sections(lf: LightFrame, ax: Axis, x: np.ndarray):
    """The section of each point (numpy, for the tests): ``(sector, band)``."""
    mi, dr = backend()
    _, _, _, sector, band = point_coordinates(mi, dr, lf, ax, upload(x, "v3"))
    dr.eval(sector, band)
    return download(sector).astype(np.int64), download(band).astype(np.int64)


def listed(lf: LightFrame, ax: Axis, pc: Pieces, x_dr) -> np.ndarray:
    """The length of each point's section list (numpy ``int64``): one lane a
    point, the section lookup alone (for the blocks of ``clip_block``)."""
    mi, dr = backend()
    _, _, _, sector, band = point_coordinates(mi, dr, lf, ax, x_dr)
    cell = sector * ax.bands + band
    n = dr.gather(mi.UInt32, pc.offsets, cell + 1) - dr.gather(mi.UInt32, pc.offsets, cell)
    dr.eval(n)
    return download(n).astype(np.int64)


def clip_block(lf: LightFrame, ax: Axis, pc: Pieces, x_dr, own_dr, p0: int, lanes: int,
               test_pairs: bool = True, bounding_tests: bool = True, enabled: tuple = (True,) * 5,
               longest: int | None = None):
    """One kernel, one lane a point (points ``p0 .. p0 + lanes - 1``): the
    section lookup, the loop over the section's pieces, the five tests
    (``bounding_tests``) and the pair test of each survivor's parent
    (``test_pairs``; without it every survivor is emitted with an empty
    interval, for the tests' oracle); ``longest``, the block's longest
    list, bounds the hit buffer; ``enabled`` switches single tests off
    (for the oracle: each test alone must keep every occluder). Returns ``(Hits, counts)``, ``counts``
    the totals of ``listed``, each of ``TESTS`` (rejected) and ``pairs``."""
    mi, dr = backend()
    longest = pc.longest if longest is None else longest  # bounds the hit buffer
    capacity = min(lanes * max(longest, 1), int(lanes * _hint["hits_per_point"])) + 1024
    two_pi = 2.0 * np.pi
    while True:
        p = dr.arange(mi.UInt32, lanes)
        pg = p + opaque(p0, "u32")
        xp, ownp = dr.gather(mi.Vector3d, x_dr, pg), dr.gather(mi.UInt32, own_dr, pg)
        along, h_f, v, m, near = lf.frame(xp)
        theta, t, h, sector, band = point_coordinates(mi, dr, lf, ax, xp)
        a0 = dr.atan2(h, t)
        a1 = dr.atan2(h, t - lf.length)
        t_lo, t_hi = dr.minimum(t, 0.0), dr.maximum(t, lf.length)
        t_foot = along / lf.length
        cell = sector * ax.bands + band
        first = dr.gather(mi.UInt32, pc.offsets, cell)
        n = dr.gather(mi.UInt32, pc.offsets, cell + 1) - first
        apply = ~near if bounding_tests else mi.Bool(False)
        buffer = HitBuffer(mi, dr, capacity, p)
        emit_hit = buffer.emit
        b = pc.bounds

        def body(k, r1, r2, r3, r4, r5, pairs, hits):
            piece = dr.gather(mi.UInt32, pc.ids, first + k)
            tri = dr.gather(mi.UInt32, pc.parent, piece)
            d = theta - dr.gather(mi.Float64, b["theta_lo"], piece)
            d = dr.select(d < 0.0, d + two_pi, d)
            ok1 = d <= dr.gather(mi.Float64, b["theta_span"], piece)            # 1. half-plane
            ok2 = dr.gather(mi.Float64, b["rho_min"], piece) <= h                # 2. radius
            ok3 = (dr.gather(mi.Float64, b["t_max"], piece) >= t_lo) \
                & (dr.gather(mi.Float64, b["t_min"], piece) <= t_hi)             # 3. slab along the axis
            ok4 = dr.gather(mi.Float64, b["a0_min"], piece) <= a0                # 4. the end-0 flap
            ok5 = dr.gather(mi.Float64, b["a1_max"], piece) >= a1                # 5. the end-1 flap
            ok1, ok2, ok3, ok4, ok5 = (ok if on else mi.Bool(True)
                                       for ok, on in zip((ok1, ok2, ok3, ok4, ok5), enabled))
            own = tri == ownp
            one, zero = mi.UInt32(1), mi.UInt32(0)
            live = ~own & apply
            r1 += dr.select(live & ~ok1, one, zero)
            live &= ok1
            r2 += dr.select(live & ~ok2, one, zero)
            live &= ok2
            r3 += dr.select(live & ~ok3, one, zero)
            live &= ok3
            r4 += dr.select(live & ~ok4, one, zero)
            live &= ok4
            r5 += dr.select(live & ~ok5, one, zero)
            test = ~own & (~apply | (ok1 & ok2 & ok3 & ok4 & ok5))
            if test_pairs:
                def pair_test(tri, xp, v, m, h_f, near, t_foot):
                    d0, d1, d2 = (dr.gather(mi.Vector3d, w, tri) - xp for w in pc.v)
                    can_hide = dr.gather(mi.Bool, pc.can_hide, tri)
                    lo, hi = occluded_interval(mi, dr, d0, d1, d2, lf.u, v, m, h_f, near, can_hide, lf.beta_min)
                    lo_t, hi_t = t_foot + lo / lf.length, t_foot + hi / lf.length
                    emit = (hi_t > lo_t) & (hi_t > 0.0) & (lo_t < 1.0)
                    emit_hit(tri, lo_t, hi_t, emit)
                    return emit

                emit = dr.if_stmt((tri, xp, v, m, h_f, near, t_foot), test, pair_test, lambda *_: mi.Bool(False))
            else:
                emit = test
                emit_hit(tri, mi.Float64(0.0), mi.Float64(0.0), emit)
            return (k + 1, r1, r2, r3, r4, r5, pairs + dr.select(test, one, zero), hits + dr.select(emit, one, zero))

        z = [dr.zeros(mi.UInt32, lanes) for _ in range(7)]
        _, r1, r2, r3, r4, r5, pairs, per_point = dr.while_loop((mi.UInt32(0), *z), lambda k, *_: k < n, body)
        dr.eval(*buffer.arrays(), r1, r2, r3, r4, r5, pairs, per_point, n)
        found = int(download(buffer.counter)[0])
        if found <= capacity:
            break
        capacity = found + 1024  # the buffer overflowed: this block again, with room for every hit
    _hint["hits_per_point"] = max(4.0, 1.25 * found / max(1, lanes))
    counts = {"listed": int(download(n).sum(dtype=np.int64)), "pairs": int(download(pairs).sum(dtype=np.int64))}
    for name, r in zip(TESTS, (r1, r2, r3, r4, r5)):
        counts[name] = int(download(r).sum(dtype=np.int64))
    return buffer.hits(found, per_point, lanes), counts
