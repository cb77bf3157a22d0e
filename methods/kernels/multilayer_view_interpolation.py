"""Kernel: multi-layer view interpolation's morph
(``methods.algorithms.multilayer_view_interpolation``): every layer of the
two end maps' multi-level maps forward-warped to the in-between light
positions, the nearest of all the warps per cell, and the optional hole
filling.

Each layer L of an end map is a dense ``[r, r]`` map: the L-th hit of each
cell's ray (``inf`` where the ray has fewer hits). The layers of both ends
go to view interpolation's warp kernel as ``E = L0 + L1`` end maps
(``methods.kernels.view_interpolation.warp``: one lane a (view, map, row,
column), spans between neighbouring texels of one surface within the same
layer, ``scatter_reduce(Min)`` z-buffering, float64), end 0's layers first.
``nearest``: one lane a (view, cell), a symbolic loop (``dr.while_loop``)
over the ``E`` warps keeping the strictly nearer one, so that ties go to
the earlier map (end 0, then the shallower layer); a cell is covered (not a
hole) where a first layer's warp covers it, background included, or a
deeper layer's warp lands a surface on it: with one layer per end
it is view interpolation's ``combine`` (end 1 only where strictly nearer)
and the morphed maps are bit-identical to view interpolation's. The hole
filling is view interpolation's ``fill``.

Spans join texels of the same layer only: where a surface is in layer 1
of cell k (behind a blocker) and in layer 0 of cell k + 1, the two texels
are not joined, and only their own cells' candidates cover the seam (no
crack where the two land in neighbouring cells, as on a flat floor; a
stretched surface can leave a one-span crack there).

Blocks: at most ``LANES`` warp lanes (``views_per_block`` with ``E``
maps), at least one view. Work: the warp counts ``texel_reads`` (R x R per
layer map and position); the densified layers come from numpy (one pass
over the records at the boundary)."""

from __future__ import annotations

import numpy as np

from . import backend, download, opaque
from .view_interpolation import fill, quotient, views_per_block, warp

INF = float("inf")


def dense_layers(offsets: np.ndarray, depth: np.ndarray, triangle: np.ndarray | None, resolution: int,
                 layers: int):
    """A multi-level map's records (cell-major, each cell's in increasing
    distance) as ``[layers, r, r]`` float32 depth maps (``inf`` past a
    cell's last hit) and int32 triangle ids (``-1``; None without
    ``triangle``). Layer 0 is the first hit of each cell."""
    cells = resolution * resolution
    counts = np.diff(np.asarray(offsets, dtype=np.int64))
    cell = np.repeat(np.arange(cells), counts)
    layer = np.arange(len(cell)) - np.repeat(np.asarray(offsets[:-1], dtype=np.int64), counts)
    keep = layer < layers
    out = np.full((layers, cells), np.inf, dtype=np.float32)
    out[layer[keep], cell[keep]] = np.asarray(depth, dtype=np.float32)[keep]
    out_ids = None
    if triangle is not None:
        out_ids = np.full((layers, cells), -1, dtype=np.int32)
        out_ids[layer[keep], cell[keep]] = np.asarray(triangle, dtype=np.int32)[keep]
        out_ids = out_ids.reshape(layers, resolution, resolution)
    return out.reshape(layers, resolution, resolution), out_ids


def nearest(depth, covered, ids, n_views: int, n_maps: int, cells: int, second_first: int):
    """The nearest of ``n_maps`` warps per (view, cell) (a later map only
    where strictly nearer): ``(depth, covered, ids)`` of ``V * cells``
    lanes, from warps indexed ``(v E + e) cells + cell``. Maps 0 and
    ``second_first`` are the ends' first layers: their warps cover a cell
    with a surface or with background (what the end sees there, as in view
    interpolation); a deeper layer's warp covers only where a surface lands
    (its ``inf`` is "no further hit behind the first", which says nothing of
    what an in-between position sees)."""
    mi, dr = backend()
    lane = dr.arange(mi.UInt32, n_views * cells)
    cells_u = opaque(cells, "u32")
    v = quotient(lane, opaque(float(cells)))
    cell = lane - v * cells_u
    base = v * opaque(n_maps, "u32") * cells_u + cell  # map 0's warp of this (view, cell)
    with_ids = ids is not None
    best = dr.gather(mi.Float64, depth, base)
    cov = dr.gather(mi.Bool, covered, base)
    state = (mi.UInt32(1), best, cov) + ((dr.gather(mi.Int32, ids, base),) if with_ids else ())

    def body(e, best, cov, *best_id):
        idx = base + e * cells_u
        d = dr.gather(mi.Float64, depth, idx)
        nearer = d < best
        best = dr.select(nearer, d, best)
        first = e == second
        cov = cov | (dr.gather(mi.Bool, covered, idx) & (first | dr.isfinite(d)))
        if with_ids:
            best_id = (dr.select(nearer, dr.gather(mi.Int32, ids, idx), best_id[0]),)
        return (e + 1, best, cov) + best_id

    maps_u, second = opaque(n_maps, "u32"), opaque(second_first, "u32")
    _, best, cov, *best_id = dr.while_loop(state, lambda e, *_: e < maps_u, body)
    out_ids = best_id[0] if with_ids else None
    dr.eval(best, cov, out_ids)
    return best, cov, out_ids


def morph(layers0: np.ndarray, layers1: np.ndarray, ids0, ids1, positions: np.ndarray, length: float, dx: float,
          connect: float, holes: str):
    """The morphed maps at ``positions`` from the end maps' layers
    (``layers0 [L0, r, r]`` taken at light position 0, ``layers1 [L1, r,
    r]`` at 1; ids likewise or None): ``(maps, ids, hole_texels)``, lists
    with one ``[r, r]`` float32 map (and int32 ids, or None) and one count
    of cells that no warp of any layer covers, a position."""
    r = layers0.shape[-1]
    cells = r * r
    with_ids = ids0 is not None
    ends = np.concatenate([layers0, layers1])
    s_src = np.array([0.0] * len(layers0) + [1.0] * len(layers1))
    end_ids = np.concatenate([ids0, ids1]) if with_ids else None
    n_maps = len(ends)
    maps, map_ids, hole_texels = [], [], []
    block = views_per_block(len(positions), n_maps, r)
    for v0 in range(0, len(positions), block):
        pos = np.asarray(positions[v0:v0 + block], dtype=np.float64)
        n = len(pos)
        depth, covered, ids = warp(ends, s_src, pos, length, dx, connect, end_ids)
        depth, covered, ids = nearest(depth, covered, ids, n, n_maps, cells, len(layers0))
        cov = download(covered).reshape(n, cells)
        hole_texels += [int(h) for h in (cells - cov.sum(axis=1))]
        if holes == "nearest":
            depth, ids = fill(depth, covered, ids, n * r, r)
        maps += list(download(depth).reshape(n, r, r).astype(np.float32))
        map_ids += list(download(ids).reshape(n, r, r).astype(np.int32)) if with_ids else [None] * n
    return maps, map_ids, hole_texels
