"""Exact clipping where the light lies in, on or next to a triangle's plane,
edge or vertex (issue 21, item 1): a tube flush in a ceiling, a wall
containing the light, a light along a triangle's edge, a light inside a
triangle.

The oracle is an independent float64 brute force: N shadow rays per point
toward the centres of N equal pieces of the light, a Moller-Trumbore test
against OPEN triangles, counting a hit only strictly between the point and
the light (on opposite sides of its plane, the light point off it by more
than rounding), the horizon applied. Each
visibility boundary flips at most one ray, and a triangle's occluded set is
one interval per point (two boundaries), so ``|brute - exact| <= 2 T / N``
deterministically (T triangles). Mitsuba's float32 rays are no oracle here:
with a light along a blocker's edge they err themselves (the truth and
``path_traced`` warn)."""

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from conftest import BASE_SCENE, REPO
from test_clipping import exact_visibility  # every (point, triangle) pair clipped
from methods.in_plane import IN_PLANE_EPS, light_in_plane_warning, light_line_in_plane
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import scene_from_dict

RAYS = 4096
D_MIN = 1e-9  # the point's own surface and its rounding: no blocker here lies that close
# "strictly between": the light point is off the triangle's plane by more than
# D_EDGE * R (R: the largest coordinate), on the other side from the point.
# The side is taken from the signed distances (rounding ~1e-16 R), not from
# Moller-Trumbore's t, whose 1 - t is only good to ~1e-14 here; lights 1e-12
# off a plane are resolved 30x above D_EDGE, rounding lies 30x below it.
D_EDGE = 1e-14


def brute_visibility(light, x, tris, normal=None, rays=RAYS):
    """Visible fraction of the light from each point ``x [P, 3]``, float64."""
    t = (np.arange(rays) + 0.5) / rays
    targets = light.point(t)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    reach = D_EDGE * max(np.abs(tris).max(), np.abs(targets).max(), np.abs(x).max())
    side_light = np.einsum("rtk,tk->rt", targets[:, None, :] - v0[None], n)  # [R, T]
    out = np.empty(len(x))
    for i, p in enumerate(x):
        d = targets - p  # [R, 3]: the ray, from the point to the light point
        side_point = np.einsum("tk,tk->t", p[None] - v0, n)  # [T]
        between = (side_point[None] * side_light < 0) & (np.abs(side_light) > reach) & \
            (np.abs(side_point)[None] > D_MIN)
        pvec = np.cross(d[:, None, :], e2[None])  # [R, T, 3]
        det = np.einsum("tk,rtk->rt", e1, pvec)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = p[None] - v0  # [T, 3]
            u = np.einsum("tk,rtk->rt", s, pvec) * inv
            v = np.einsum("rk,tk->rt", d, np.cross(s, e1)) * inv
            hit = between & (det != 0) & (u > 0) & (v > 0) & (u + v < 1)  # the open triangle
        lit = ~hit.any(axis=1)
        if normal is not None:
            lit &= d @ normal[i] > 0
        out[i] = lit.mean()
    return out


def quad(a, b, c, d):
    return np.array([[a, b, c], [a, c, d]], dtype=float)


LIGHT = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
BLOCKER = np.array([[[-0.6, -0.5, 1.0], [0.6, -0.4, 1.0], [0.1, 0.6, 1.0]]])  # fig15's
CEILING = quad([-3, -3, 2], [3, -3, 2], [3, 3, 2], [-3, 3, 2])
WALL = quad([-3, 0, 1.5], [3, 0, 1.5], [3, 0, 3], [-3, 0, 3])  # the plane y = 0 holds the light
ALONG_EDGE = np.array([[[-1.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 0.7, 2.6]]])  # its edge is the light
AROUND = np.array([[[-2.0, -0.8, 2.0], [2.0, -0.8, 2.0], [0.0, 1.5, 2.0]]])  # the light inside it
CONTACTS = {"flush ceiling": CEILING, "wall containing the light": WALL, "light along an edge": ALONG_EDGE,
            "light inside a triangle": AROUND}


def floor_points(count=12, seed=0):
    g = np.linspace(-2.5, 2.5, count)
    x = np.array([[a, b, 0.0] for a in g for b in g])
    return x + np.random.default_rng(seed).uniform(-0.05, 0.05, x.shape) * [1, 1, 0]


@pytest.mark.parametrize("name", CONTACTS)
def test_triangles_holding_the_light_hide_nothing(name):
    """Closed form: alone with the floor they hide nothing (visibility 1
    exactly); the brute force agrees."""
    tris = CONTACTS[name]
    assert light_line_in_plane(LIGHT, tris).all()
    x = floor_points()
    exact = exact_visibility(LIGHT, x, tris)
    assert np.all(exact == 1.0), exact.min()
    assert np.all(brute_visibility(LIGHT, x, tris) == 1.0)


@pytest.mark.parametrize("name", CONTACTS)
def test_with_a_blocker_equals_the_float64_brute_force(name):
    tris = np.concatenate([CONTACTS[name], BLOCKER])
    x = floor_points()
    exact = exact_visibility(LIGHT, x, tris)
    brute = brute_visibility(LIGHT, x, tris)
    assert np.abs(exact - brute).max() <= 2 * len(tris) / RAYS + 1e-12
    # the blocker does cast its penumbra, and nothing else does
    alone = exact_visibility(LIGHT, x, BLOCKER)
    assert np.array_equal(exact, alone)
    assert ((alone > 0) & (alone < 1)).any()


@pytest.mark.parametrize("offset, expected", [(1e-12, 0.0), (-1e-12, 1.0), (0.0, 1.0)])
def test_light_just_behind_or_in_front_of_the_ceiling(offset, expected):
    """A light 1e-12 above the ceiling is behind it (all hidden), 1e-12
    below it is in front (all visible): float64 resolves both."""
    light = Light(LIGHT.end0 + [0, 0, offset], LIGHT.end1 + [0, 0, offset], np.ones(3))
    x = floor_points(6)
    exact = exact_visibility(light, x, CEILING)
    assert np.abs(exact - expected).max() <= 1e-12  # the two triangles' intervals meet up to rounding
    assert np.all(brute_visibility(light, x, CEILING) == expected)


def test_in_plane_predicate_resolves_offsets_of_1e12_of_the_size():
    for scale in (1e-3, 1.0, 1e3):
        tri = AROUND * scale
        for off in (1e-12, -1e-12):
            light = Light(LIGHT.end0 * scale + [0, 0, off * scale], LIGHT.end1 * scale, np.ones(3))
            assert not light_line_in_plane(light, tri).any()
        assert light_line_in_plane(Light(LIGHT.end0 * scale, LIGHT.end1 * scale, np.ones(3)), tri).all()
    # rotated into place: the coordinates' rounding stays inside the bound
    for angle in np.linspace(0.1, 3.0, 7):
        c, s = np.cos(angle), np.sin(angle)
        rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        light = Light(LIGHT.end0 @ rot.T, LIGHT.end1 @ rot.T, np.ones(3))
        assert light_line_in_plane(light, CEILING @ rot.T).all()
        assert light_line_in_plane(light, ALONG_EDGE @ rot.T).all()
    assert IN_PLANE_EPS < 1e-14


def _orthonormal(n):
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e = np.cross(n, a)
    e /= np.linalg.norm(e)
    return n, e, np.cross(n, e)


PLACEMENTS = ("in plane", "along edge", "through vertex", "crossing near edge")


@given(st.sampled_from(PLACEMENTS), st.sampled_from((0.0, 1e-12, -1e-12)),
       st.integers(0, 2 ** 31 - 1))
@example("in plane", 0.0, 0)
@example("along edge", 1e-12, 1)
@example("along edge", 0.0, 45)  # an end 1e-16 M off the plane near a vertex: a bound relative to the permanent missed it
@example("in plane", 0.0, 12103)  # Moller-Trumbore's 1 - t is off by 1.4e-14 here: the oracle takes sides instead
def test_light_in_on_or_near_a_triangle_agrees_with_dense_rays(placement, offset, seed):
    """Light segments placed in, on and within 1e-12 of a triangle's plane,
    edge and vertex, with a second random blocker: exact clipping equals
    the dense float64 brute force to its resolution (2 T / N)."""
    rng = np.random.default_rng(seed)
    tri = rng.uniform(-1, 1, (3, 3)) + [0, 0, 2.0]
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    normal = np.cross(e1, e2)
    if np.linalg.norm(normal) < 0.2 * np.linalg.norm(e1) * np.linalg.norm(e2):
        return  # a sliver: its plane is not what the placement is about
    n, a, b = _orthonormal(normal)
    if placement == "in plane":  # an arbitrary segment of the plane, partly inside the triangle
        p0 = tri[0] + rng.uniform(-0.5, 1.0) * e1 + rng.uniform(-0.5, 1.0) * e2
        p1 = p0 + rng.uniform(0.3, 1.5) * (a * np.cos(seed) + b * np.sin(seed))
    elif placement == "along edge":  # on the edge's line, overhanging either end
        p0 = tri[0] + rng.uniform(-0.3, 0.5) * e1
        p1 = tri[0] + rng.uniform(0.6, 1.3) * e1
    elif placement == "through vertex":  # out of the plane, through a vertex (offset along the normal)
        d = rng.normal(size=3)
        p0, p1 = tri[1] - rng.uniform(0.2, 1.0) * d, tri[1] + rng.uniform(0.2, 1.0) * d
    else:  # piercing the plane within the offset of an edge
        mid = tri[0] + 0.5 * e1
        d = n + 0.3 * rng.normal(size=3)
        p0, p1 = mid - 0.8 * d, mid + 0.8 * d
    p0, p1 = p0 + offset * n, p1 + offset * n
    if np.linalg.norm(p1 - p0) < 0.1:
        return
    light = Light(p0, p1, np.ones(3))
    other = rng.uniform(-1, 1, (1, 3, 3)) * [1.5, 1.5, 0.5] + [0, 0, 1.2]
    tris = np.concatenate([tri[None], other])
    x = rng.uniform(-2, 2, (12, 3)) * [1, 1, 0] + [0, 0, -0.5]
    # points in the triangle's plane see it edge-on (the rays lie in it) and
    # points next to the light see it at a vanishing distance: both left out
    keep = (np.abs((x - tri[0]) @ n) > 1e-2)
    t = np.clip((x - p0) @ (p1 - p0) / np.dot(p1 - p0, p1 - p0), 0, 1)
    keep &= np.linalg.norm(p0 + t[:, None] * (p1 - p0) - x, axis=1) > 1e-2
    x = x[keep]
    if not len(x):
        return
    exact = exact_visibility(light, x, tris)
    brute = brute_visibility(light, x, tris, rays=2048)
    assert np.abs(exact - brute).max() <= 2 * len(tris) / 2048 + 1e-12


def _issue_scene(extra):
    d = {k: (v.copy() if isinstance(v, dict) else list(v)) for k, v in BASE_SCENE.items()}
    d["name"] = "flush"
    d["camera"] = {"eye": [0.0, -2.9, 1.5], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov": 60.0,
                   "resolution": [32, 32]}
    d["objects"] = list(BASE_SCENE["objects"]) + [
        {"type": "triangle", "points": BLOCKER[0].tolist(), "material": "floor", "name": "blocker"}] + extra
    return scene_from_dict(d)


ISSUE_EXTRAS = {
    "flush ceiling": [{"type": "quad", "points": [[-3, -3, 2], [3, -3, 2], [3, 3, 2], [-3, 3, 2]],
                       "material": "floor", "name": "ceiling"}],
    "light along an edge": [{"type": "triangle", "points": ALONG_EDGE[0].tolist(), "material": "floor",
                             "name": "fin"}],
    "light inside a triangle": [{"type": "triangle", "points": AROUND[0].tolist(), "material": "floor",
                                 "name": "plate"}],
}


@pytest.mark.parametrize("name", ISSUE_EXTRAS)
def test_exact_and_light_buffer_on_the_issue_scenes(name):
    """The issue's scenes end to end: exact and the light buffer on the
    G-buffer's points equal the brute force (own triangle left out,
    horizon applied) to its resolution, and the scene warns that Mitsuba's
    rays are unreliable there."""
    scene = _issue_scene(ISSUE_EXTRAS[name])
    prepared = prepare(scene)
    gb = prepared.gbuffer
    want = np.empty(gb.count)
    for tri in range(scene.triangle_count):
        own = gb.triangle == tri
        if own.any():
            others = np.delete(scene.triangles, tri, axis=0)
            want[own] = brute_visibility(scene.light, gb.position[own], others, gb.normal[own], rays=1024)
    bound = 2 * (scene.triangle_count - 1) / 1024 + 1e-6  # float32 images
    for method in ("exact", "light_buffer"):
        got = run_method(method, prepared).images["visibility"].reshape(-1)[gb.pixel]
        assert np.abs(got - want).max() <= bound, method
    warning = light_in_plane_warning(scene)
    assert warning is not None and ISSUE_EXTRAS[name][0]["name"] in warning and "blocker" not in warning


def test_no_warning_for_ordinary_scenes():
    d = {k: (v.copy() if isinstance(v, dict) else list(v)) for k, v in BASE_SCENE.items()}
    d["name"] = "plain"
    assert light_in_plane_warning(scene_from_dict(d)) is None


def test_float32_renderers_warn_on_a_flush_light(capsys):
    """Mitsuba's float32 rays are no oracle where the light lies in a surface:
    path_traced's result and the truth render both say so, naming the objects."""
    from reference.cache import render_with, truth_settings

    scene = _issue_scene(ISSUE_EXTRAS["flush ceiling"]).with_resolution(8, 8)
    result = run_method("path_traced", prepare(scene), {"spp": 4})
    assert any("ceiling" in w and "float32" in w for w in result.warnings)
    render_with(scene, truth_settings(16, 0))
    err = capsys.readouterr().err
    assert "warning: truth of flush" in err and "ceiling" in err
    assert run_method("path_traced", prepare(scene_from_dict(BASE_SCENE | {"name": "plain"})), {"spp": 4}).warnings == []


def test_check_scene_notes_a_flush_light(capsys):
    from cli.main import main

    flush, plain = REPO / "scenes/stress/flush_tube.toml", REPO / "scenes/fig15.toml"
    assert main(["check-scene", str(flush), str(plain)]) == 0
    out = capsys.readouterr().out.splitlines()
    notes = [line for line in out if ": note: " in line]
    assert len(notes) == 1 and notes[0].startswith(str(flush)) and "ceiling, baffle, fin" in notes[0]
