"""Invariances of the polygonal shadow map found by an adversarial pass:
scaled copies of a scene, and the cost of its pairing and diagnostics."""

import dataclasses

import numpy as np

from methods.raycast import RayCaster
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.algorithms.polygonal_shadow_map.multilevel_map import render_multilevel_map
from methods.shadow_maps import MapFrame, fit_frame
from conftest import SCENES


def _scaled(scene, a):
    cam = dataclasses.replace(scene.camera, eye=scene.camera.eye * a, target=scene.camera.target * a)
    light = dataclasses.replace(scene.light, end0=scene.light.end0 * a, end1=scene.light.end1 * a)
    return dataclasses.replace(scene, camera=cam, light=light, triangles=scene.triangles * a, _hash=[])


def test_multilevel_map_records_the_same_hits_in_a_scaled_scene():
    """The layer restart had an absolute 1e-5 in it: fig18b scaled by 1e-2
    lost a record (1e-4: 33) and a pixel's visibility moved by 0.72."""
    scene = load_scene(SCENES / "fig18b.toml").with_resolution(32, 32)
    base = prepare(scene)
    ref = run_method("polygonal_shadow_map", base, {"resolution": 96, "fallback": "exact"})
    for a in (1e-2, 1e-4):
        small = _scaled(scene, a)
        prepared = prepare(small)
        frame = fit_frame(small.light, prepared.gbuffer.position, 96, small.triangles.reshape(-1, 3))
        frame0 = fit_frame(scene.light, base.gbuffer.position, 96, scene.triangles.reshape(-1, 3))
        for s in (0.0, 1.0):
            m = render_multilevel_map(prepared.caster, frame, s)
            m0 = render_multilevel_map(base.caster, frame0, s)
            assert np.array_equal(m.counts, m0.counts), (a, s, m.records, m0.records)
        r = run_method("polygonal_shadow_map", prepared, {"resolution": 96, "fallback": "exact"})
        valid = ref.images["valid"] & r.images["valid"]
        diff = np.abs(r.images["visibility"] - ref.images["visibility"])[valid]
        assert diff.max() < 1e-4, (a, diff.max())


def test_layer_restart_has_no_absolute_unit():
    """Two plates 2e-6 apart in a scene of size 1e-4: both are recorded."""
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0.02], [1, 0, 0.02], [0, 1, 0.02]]]) * 1e-4
    caster = RayCaster(tri)
    origin = np.array([0.2, 0.2, 1.0]) * 1e-4
    # a 4 x 4 map looking straight down from origin, 1e-2 wide: every ray meets both plates
    frame = MapFrame(origin, np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, 0, -1.0]), 1e-4,
                     (-1e-2, 1e-2), (-1e-2, 1e-2), 4)
    mlm = render_multilevel_map(caster, frame, 0.0)
    assert np.array_equal(mlm.counts, np.full(16, 2))
    assert np.array_equal(mlm.triangle.reshape(16, 2), np.tile([1, 0], (16, 1)))  # the upper plate first


def _pair_all(cp0, cp1, frame, tolerance):
    """Reference: every pair of one row and kind measured (the quadratic
    form pair_by_points had), nearest in cells, then the same
    mutual-nearest rounds: what differs is only which pairs are measured."""
    from methods.algorithms.polygonal_shadow_map.critical_points import _lines, mutual_nearest_rounds
    g0 = cp0["row"] * 2 + cp0["kind"]
    g1 = cp1["row"] * 2 + cp1["kind"]
    i, j = np.nonzero(g0[:, None] == g1[None, :])
    dist = np.linalg.norm(cp0["point"][i] - cp1["point"][j], axis=1)
    dist = dist / frame.column_size(np.maximum(cp0["depth"][i], cp1["depth"][j]))  # in cells, as pair_by_points
    near = dist <= tolerance
    i, j, dist = i[near], j[near], dist[near]
    n0, n1 = len(g0), len(g1)
    partner0, partner1 = mutual_nearest_rounds(i, j, dist, n0, n1)  # the rounds are not what is tested
    i0 = np.nonzero(partner0 >= 0)[0]
    return _lines(cp0, cp1, i0, partner0[i0]), partner0 >= 0, partner1 >= 0


def _frame(resolution=20):
    from methods.shadow_maps import MapFrame
    return MapFrame(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), 1.0,
                    (-1.0, 1.0), (-1.0, 1.0), resolution)


def test_pair_by_points_measures_only_a_window_and_pairs_as_all_pairs_would(rng):
    from methods.algorithms.polygonal_shadow_map.critical_points import pair_by_points
    frame = _frame()
    for trial in range(200):
        n0, n1 = rng.integers(0, 50, 2)

        def points(n):
            p = np.round(rng.normal(size=(n, 3)) * rng.choice([0.01, 0.1, 1.0]), int(rng.integers(1, 4)))  # ties
            return {"row": rng.integers(0, 3, n), "kind": rng.integers(0, 2, n), "col": rng.random(n),
                    "depth": np.abs(p[:, 2]) + rng.random(n), "tri": np.full(n, -1), "point": p}
        cp0, cp1 = points(n0), points(n1)
        if n0 and n1 and trial % 3 == 0:
            cp1["point"][:min(n0, n1)] = cp0["point"][:min(n0, n1)]  # coincident points
        tol = float(rng.choice([0.0, 0.5, 2.0, 10.0, 1e6]))
        got = pair_by_points(cp0, cp1, frame, tol, block=int(rng.integers(1, 50)))
        want = _pair_all(cp0, cp1, frame, tol)
        for k in want[0]:
            assert np.array_equal(got[0][k], want[0][k]), (trial, k)
        assert np.array_equal(got[1], want[1]) and np.array_equal(got[2], want[2]), trial


def test_pair_by_points_is_not_quadratic_in_a_rows_points(monkeypatch):
    """A comb of 20 000 silhouettes in one row (measured before: 4e8 pairs;
    a 300-post comb at resolution 2000 spent 45 s here against 24 s for
    both maps). The pairs measured are counted where they are made (each
    block's candidate (i, j) ranges, ``expand_ranges``): a window of the
    tolerance holds at most 2 partners here (points 2 cells apart, a
    tolerance of 2 cells), so at most 2n pairs, where every pair of the row
    is n^2 / 2 = 2e8."""
    import methods.algorithms.polygonal_shadow_map.critical_points as cp
    from methods.algorithms.polygonal_shadow_map.critical_points import pair_by_points
    n = 20000
    x = np.arange(n, dtype=np.float64) * 0.2  # cells of 0.1 at depth 1: 2 cells apart
    p0 = np.stack([x, np.zeros(n), np.ones(n)], axis=1)
    cp0 = {"row": np.zeros(n, np.int64), "kind": np.zeros(n, np.int64), "col": x, "depth": np.ones(n),
           "tri": np.full(n, -1), "point": p0}
    cp1 = dict(cp0, point=p0 + [0.05, 0, 0])
    measured = []
    real = cp.expand_ranges

    def counted(starts, lengths):
        i, j = real(starts, lengths)
        measured.append(len(i))
        return i, j

    monkeypatch.setattr(cp, "expand_ranges", counted)
    lines, m0, m1 = pair_by_points(cp0, cp1, _frame(), 2.0)
    assert m0.all() and m1.all() and np.array_equal(lines["a0"], x)
    assert measured and n <= sum(measured) <= 2 * n, sum(measured)  # each point's partner, and at most 2 each


def test_crossed_line_pairs_counts_as_all_pairs_would(rng):
    from methods.algorithms.polygonal_shadow_map.critical_points import crossed_line_pairs
    for trial in range(300):
        m = int(rng.integers(0, 40))
        row = np.sort(rng.integers(0, 3, m))
        a0, a1 = rng.integers(0, 5, m) * 0.5, rng.integers(0, 5, m) * 0.5  # many ties
        order = np.lexsort((a0, row))
        lines = {"row": row[order].astype(np.int32), "a0": a0[order], "a1": a1[order]}
        want = sum(1 for i in range(m) for j in range(i + 1, m) if lines["row"][i] == lines["row"][j]
                   and (lines["a0"][i] - lines["a0"][j]) * (lines["a1"][i] - lines["a1"][j]) < 0)
        offsets = np.searchsorted(lines["row"], np.arange(4))
        assert crossed_line_pairs(lines, offsets) == want, trial


class _CountingNumpy:
    """numpy as a module sees it, counting the elements of every array its
    functions take and return: the work of code that is vectorized through
    numpy (a pairwise form, blocked or not, passes every pair through one)."""

    def __init__(self):
        self.elements = 0

    def __getattr__(self, name):
        attr = getattr(np, name)
        if not callable(attr) or isinstance(attr, type):
            return attr  # types (np.int64 as a dtype), constants, submodules

        def counted(*args, **kwargs):
            out = attr(*args, **kwargs)
            for a in (*args, *kwargs.values(), *(out if isinstance(out, tuple) else (out,))):
                for x in (a if isinstance(a, (tuple, list)) else (a,)):
                    if isinstance(x, np.ndarray):
                        self.elements += x.size
            return out

        return counted


def test_crossed_line_pairs_is_not_quadratic_in_a_rows_lines(monkeypatch):
    """60 000 lines in one row, all crossed (1.8e9 pairs measured one by one
    before, 35 s; a 500x500 grid with pairing=primitive, scan-line: 5.4 s of
    diagnostics against 0.7 s of method). The work is counted as the array
    elements through numpy's functions in the module: the merge count's
    16 levels (log2 m) take each line a few times, 5.9e6 = 6.2 m log2 m in
    all, bounded here by 16 m log2 m = 1.5e7; measuring the pairs (the
    block loop this replaced, 73a44aa^) puts every one of the 1.8e9 through
    them (counted: 4.5e6 at m = 3000, 1.8e7 at m = 6000, ~m^2 / 2)."""
    import methods.algorithms.polygonal_shadow_map.critical_points as cp
    from methods.algorithms.polygonal_shadow_map.critical_points import crossed_line_pairs
    m = 60000
    a0 = np.arange(m, dtype=np.float64)
    lines = {"row": np.zeros(m, np.int32), "a0": a0, "a1": -a0}
    counting = _CountingNumpy()
    monkeypatch.setattr(cp, "np", counting)
    assert crossed_line_pairs(lines, np.array([0, m])) == m * (m - 1) // 2
    assert m < counting.elements <= 16 * m * np.log2(m), counting.elements


def test_scanline_rows_of_a_mesh_crossing_the_maps_plane(monkeypatch, base_scene_dict):
    """A triangle with a vertex behind the maps' plane was tested against
    every row: a 400x400 wall rising past the light (320 000 triangles)
    took 15 s and 4.5 GB at resolution 300. Now only its part in front is
    scanned: the rows tested per triangle stay a handful, and the result
    is that of testing every row."""
    import methods.algorithms.polygonal_shadow_map.critical_points as cp
    from methods.scene_file import scene_from_dict
    d = base_scene_dict
    d["objects"].append({"type": "quad", "points": [[-3, 2, 0], [3, 2, 0], [3, 2, 4], [-3, 2, 4]],
                         "material": "floor", "subdivisions": 40})
    scene = scene_from_dict(d).with_resolution(24, 24)
    prepared = prepare(scene)
    frame = fit_frame(scene.light, prepared.gbuffer.position, 300, scene.triangles.reshape(-1, 3))
    rel = scene.triangles - frame.end0
    assert ((rel @ frame.w) <= 0).any(axis=1).sum() > 1000  # triangles reaching behind the plane
    tested = []
    expand = cp.expand_ranges

    def counting(starts, counts):
        tested.append(int(np.sum(counts)))
        return expand(starts, counts)
    monkeypatch.setattr(cp, "expand_ranges", counting)
    seg = cp.scanline_segments(scene.triangles, frame)
    monkeypatch.setattr(cp, "expand_ranges", expand)
    assert tested[0] < 8 * scene.triangle_count, (tested[0], scene.triangle_count)
    # the same segments as testing every row of the triangles that reach behind
    ys = cp.row_planes(frame)
    qe, qw = rel @ frame.e, rel @ frame.w
    crossing = ~(qw > cp.MIN_DEPTH * frame.length).all(axis=1)
    for t in np.nonzero(crossing)[0][::97]:
        f = qe[t][None, :] - ys[:, None] * qw[t][None, :]
        cut_rows = np.nonzero((f >= 0).any(axis=1) & ~(f >= 0).all(axis=1))[0]
        kept = seg["row"][seg["tri"] == t]
        assert set(kept) <= set(cut_rows)
        # every cut row whose segment reaches in front is kept
        for row in set(cut_rows) - set(kept):
            side = f[row] >= 0
            pts = [rel[t][i] + (f[row][i] / (f[row][i] - f[row][j])) * (rel[t][j] - rel[t][i])
                   for i, j in ((0, 1), (1, 2), (2, 0)) if side[i] != side[j]]
            assert all(p @ frame.w <= cp.MIN_DEPTH * frame.length for p in pts), (t, row)


def test_a_higher_tolerance_never_pairs_fewer_points(rng):
    """Nearest first in world units, a pair at a smaller depth admitted by
    a higher tolerance could take a point from two pairs admitted before
    (the first case below: 2 pairs at tolerance 1.7, 1 at 1.8)."""
    from methods.algorithms.polygonal_shadow_map.critical_points import pair_by_points
    frame = _frame(10)  # cells of 0.2 per unit depth

    def points(p):
        p = np.asarray(p, dtype=np.float64)
        n = len(p)
        return {"row": np.zeros(n, np.int64), "kind": np.zeros(n, np.int64), "col": p[:, 0] * 10,
                "depth": p[:, 2], "tri": np.full(n, -1), "point": p}
    cases = [([[0.27, 0, 0.69], [0.64, 0, 0.56]], [[0.44, 0, 0.56], [0.82, 0, 0.69]]),
             ([[0.0, 0, 1.0], [0.6, 0, 0.48]], [[0.28, 0, 0.58], [0.73, 0, 0.81]])]
    for _ in range(400):
        cases.append(tuple(np.round(rng.random((int(rng.integers(1, 5)), 3)) * [1, 0, 1] + [0, 0, 0.2], 2)
                           for _ in range(2)))
    tolerances = np.linspace(0.1, 3.0, 30)
    for k, (p0, p1) in enumerate(cases):
        paired = [int(pair_by_points(points(p0), points(p1), frame, t)[1].sum()) for t in tolerances]
        assert all(b >= a for a, b in zip(paired, paired[1:])), (k, paired)


def test_scanline_points_of_a_grid_whose_lines_lie_on_row_planes(rng):
    """A flat plate cut into a grid whose grid lines fall on the rows'
    planes (to rounding): every inner row has its plate's entering and
    leaving point and nothing else. Before, rounding (a vertex 1e-16 off
    the plane, a triangle left out of a row by the row range but cut by the
    sign test, a vertex reached as q + 1 (p - q) from another edge) left
    up to 86 points in a row: 184 of 200 such grids had extra points."""
    from methods.algorithms.polygonal_shadow_map.critical_points import scanline_points, scanline_segments
    from methods.geometry import quad_grid_triangles
    from methods.shadow_maps import MapFrame
    for trial in range(60):
        res = int(rng.integers(3, 40))
        frame = MapFrame(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), 1.0,
                         (-1.0, 1.0), (-1.0, 1.0), res)
        z = float(rng.choice([0.7, 1.0, 1.3, 3.0]))
        planes = (-1 + (np.arange(res) + 0.5) * 2 / res) * z  # the rows' planes at depth z
        quad = np.array([[-0.37 * z, planes[0], z], [0.41 * z, planes[0], z], [0.41 * z, planes[-1], z],
                         [-0.37 * z, planes[-1], z]])
        seg = scanline_segments(quad_grid_triangles(quad, res - 1), frame)
        for s in (0.0, 1.0):
            cp = scanline_points(seg, frame, s, "report")
            per_row = np.bincount(cp["row"], minlength=res)
            assert np.all(per_row[1:-1] == 2), (trial, res, z, s, per_row.tolist())
