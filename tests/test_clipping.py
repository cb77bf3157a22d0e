"""Exact light clipping against brute force: 10^5 shadow rays per point,
cast by Mitsuba (an independent intersection code), toward the centres of
10^5 equal pieces of the light. Each visibility boundary can flip at most
one piece, so |brute - exact| <= (boundaries) / 10^5 deterministically; a
triangle adds at most two boundaries."""

import numpy as np
import pytest

from methods.clipping import bounding_spheres, candidate_pairs, occluded_intervals, visible_segments_from_pairs
from methods.raycast import RayCaster
from methods.scene import Light

RAYS = 100_000


def brute_force_visibility(light, x, tris):
    t = (np.arange(RAYS) + 0.5) / RAYS
    targets = light.point(t)
    caster = RayCaster(tris)
    out = np.empty(len(x))
    for i, p in enumerate(x):
        d = targets - p
        dist = np.linalg.norm(d, axis=1)
        out[i] = 1.0 - caster.occluded(p[None, :], d / dist[:, None], dist * (1 - 1e-6)).mean()
    return out


def exact_visibility(light, x, tris):
    pp = np.repeat(np.arange(len(x)), len(tris))
    pt = np.tile(np.arange(len(tris)), len(x))
    seg, _ = visible_segments_from_pairs(light, x, tris, pp, pt)
    return seg.visible_fraction()


@pytest.mark.parametrize("seed", range(6))
def test_random_triangle_soups(seed):
    rng = np.random.default_rng(seed)
    light = Light(rng.uniform(-1, 1, 3) + [0, 0, 3], rng.uniform(-1, 1, 3) + [0, 0, 3], np.ones(3))
    count = int(rng.integers(1, 10))
    centres = rng.uniform(-1, 1, (count, 1, 3)) * [1.5, 1.5, 0.8] + [0, 0, 1.5]
    tris = centres + rng.normal(0, 0.4, (count, 3, 3))
    x = rng.uniform(-2, 2, (25, 3)) * [1, 1, 0]
    exact = exact_visibility(light, x, tris)
    brute = brute_force_visibility(light, x, tris)
    assert np.abs(exact - brute).max() <= 2 * count / RAYS + 1e-9
    assert ((exact > 0) & (exact < 1)).any() or seed == 5  # the configurations do have penumbrae


def test_blocker_seen_from_neither_end():
    # The Fig. 21 hole: each end of the light is hidden from the small
    # blocker by a plate, yet the blocker shades the floor below the centre.
    light = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
    hidden = np.array([[[-0.15, -0.15, 1.0], [0.15, -0.15, 1.0], [0.0, 0.15, 1.0]]])
    plate0 = np.array([[[-0.75, -0.3, 1.5], [-0.3, -0.3, 1.5], [-0.5, 0.3, 1.5]]])
    plate1 = np.array([[[0.3, -0.3, 1.5], [0.75, -0.3, 1.5], [0.5, 0.3, 1.5]]])
    tris = np.concatenate([hidden, plate0, plate1])
    x = np.array([[0.0, 0.0, 0.0], [0.05, -0.02, 0.0], [-0.1, 0.05, 0.0]])
    exact = exact_visibility(light, x, tris)
    brute = brute_force_visibility(light, x, tris)
    assert np.abs(exact - brute).max() <= 6 / RAYS
    # the hidden blocker alone takes light from these points
    without = exact_visibility(light, x, tris[1:])
    assert np.all(without - exact > 0.05)


def test_what_lies_behind_or_beyond_does_not_occlude():
    light = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
    x = np.zeros((1, 3))
    behind = np.array([[[-1, -1, -0.5], [1, -1, -0.5], [0, 1, -0.5]]], dtype=float)
    beyond = np.array([[[-1, -1, 2.5], [1, -1, 2.5], [0, 1, 2.5]]], dtype=float)
    through_x = np.array([[[-1, -1, 0.0], [1, -1, 0.0], [0, 1, 0.0]]], dtype=float)  # the point's own surface
    for tri in (behind, beyond, through_x):
        lo, hi = occluded_intervals(light, x, tri)
        assert not (hi > lo and hi > 0 and lo < 1) or (hi - lo) < 1e-12


def test_candidate_cull_is_conservative(rng):
    light = Light(np.array([-1.0, 0.2, 2.0]), np.array([1.0, -0.3, 2.2]), np.ones(3))
    tris = rng.uniform(-1, 1, (60, 1, 3)) * [2, 2, 1] + [0, 0, 1] + rng.normal(0, 0.2, (60, 3, 3))
    x = rng.uniform(-2, 2, (300, 3)) * [1, 1, 0]
    own = np.full(len(x), -1)
    centre, radius = bounding_spheres(tris)
    pp, pt = candidate_pairs(light, x, centre, radius, own)
    all_p = np.repeat(np.arange(len(x)), len(tris))
    all_t = np.tile(np.arange(len(tris)), len(x))
    lo, hi = occluded_intervals(light, x[all_p], tris[all_t])
    occluding = (hi > lo) & (hi > 0) & (lo < 1)
    kept = np.zeros((len(x), len(tris)), dtype=bool)
    kept[pp, pt] = True
    assert kept[all_p[occluding], all_t[occluding]].all()
    assert kept.mean() < 0.5  # and it does prune


# --- points on and near the light's line (methods/clipping.py docstring) ---

EPS = np.finfo(float).eps
SWEEP = (1e-3, 1e-5, 1e-7, 1e-9, 1e-12, 0.0)


def _wall(x_pos, half=1.0):
    """A triangle in the plane x = x_pos, crossing the line y = 0, z = 2."""
    return [[x_pos, -half, 2.0 - half], [x_pos, half, 2.0 - half], [x_pos, 0.0, 2.0 + half]]


def _sweep(light, tris, foot, direction):
    """Visibility at ``foot + h * direction`` for h in SWEEP (h relative to
    the scale, here the light's length 2)."""
    return np.array([exact_visibility(light, (foot + h * 2.0 * direction)[None], np.asarray(tris, float))[0]
                     for h in SWEEP])


def _check_converges(vis, limit, scale_s):
    """|v(h) - v(0)| within float64 rounding ``64 eps S / h``, the h = 0 case
    (and every h below the switch) equal to the closed-form limit, and the
    differences never growing as h shrinks, beyond that rounding."""
    tol = [64 * EPS * scale_s / (h * 2.0) if h else 0.0 for h in SWEEP]
    diff = np.abs(vis - vis[-1])
    assert abs(vis[-1] - limit) <= 1e-12
    assert abs(vis[-2] - vis[-1]) <= 1e-12  # h = 1e-12: the on-line limit itself
    for k in range(1, len(SWEEP)):
        assert diff[k] <= diff[k - 1] + tol[k], (SWEEP[k], diff)
    return diff


LINE_LIGHT = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
# a triangle whose edge passes 3e-4 below the line (z = 2 - 3e-4), crossing
# nothing: it shades points within ~3e-4 of the line on its side only
NEAR_MISS = [[-1.5, -1.0, 2.0 - 3e-4 - 1.0], [-1.5, 1.0, 2.0 - 3e-4 - 1.0], [-1.5, 0.0, 2.0 - 3e-4]]


@pytest.mark.parametrize("direction", [(0.0, 0.0, -1.0), (0.0, 0.6, -0.8), (0.0, 1.0, 0.0)])
def test_on_line_extension_limit(direction):
    """x on the line's extension, 1 before end0: a wall crossing the line at
    x = 0.5 hides [0.5, 1] of the light (0.75 of the light length stays), in
    the limit and at every h (it is crossed at the same point in every plane
    through the line); the near-miss triangle between x and the light takes
    light only at h = 1e-3 from below."""
    d = np.array(direction)
    foot = np.array([-2.0, 0.0, 2.0])
    vis = _sweep(LINE_LIGHT, [_wall(0.5), NEAR_MISS], foot, d)
    diff = _check_converges(vis, 0.75, scale_s=3.0)
    if direction == (0.0, 0.0, -1.0):
        assert vis[0] < 0.75 - 0.1  # the near miss does shade at h = 1e-3 from below
    assert diff[1:].max() <= 1e-9


@pytest.mark.parametrize("along", [0.1, -0.999999, 1.0])
def test_on_segment_limit(along):
    """x on the light segment itself: the part between the nearest crossings
    on either side (walls at x = -0.6 and 0.5) stays visible."""
    foot = np.array([along, 0.0, 2.0])
    vis = _sweep(LINE_LIGHT, [_wall(-0.6), _wall(0.5)], foot, np.array([0.0, 0.6, -0.8]))
    walls = np.array([-0.6, 0.5])
    left = max([-1.0, *walls[walls < along]])
    right = min([1.0, *walls[walls > along]])
    _check_converges(vis, (right - left) / 2.0, scale_s=2.0)


def test_on_line_nothing_crosses():
    """Nothing crosses the line (a wall behind x, the near miss seen from
    above, a triangle beyond the line's other side): visibility 1 at every h."""
    behind = _wall(-3.0)  # crosses the line, but behind x (x = -2), away from the light
    above = [[-1.5, -1.0, 2.5], [-1.5, 1.0, 2.5], [-1.5, 0.0, 2.0 + 1e-2]]
    for foot in (np.array([-2.0, 0.0, 2.0]), np.array([3.0, 0.0, 2.0])):
        vis = _sweep(LINE_LIGHT, [behind, above, NEAR_MISS], foot, np.array([0.0, 0.0, 1.0]))
        assert np.all(vis == 1.0), vis


def test_on_line_cull_keeps_crossed_triangles():
    """The candidate cull keeps, for points on and near the line, every
    triangle the line crosses, wherever along the line."""
    x = np.array([[-2.0, 0.0, 2.0], [-2.0, 1e-15, 2.0], [0.2, 0.0, 2.0 - 1e-12], [5.0, 0.0, 2.0]])
    tris = np.array([_wall(0.5, 0.01), _wall(-0.6, 0.01), _wall(3.0, 0.01), _wall(-40.0, 0.01)])
    centre, radius = bounding_spheres(tris)
    pp, pt = candidate_pairs(LINE_LIGHT, x, centre, radius, np.full(len(x), -1))
    kept = np.zeros((len(x), len(tris)), dtype=bool)
    kept[pp, pt] = True
    assert kept.all()


@pytest.mark.parametrize("scale,shift", [(1e-3, 0.0), (1e3, 0.0), (1.0, 1e3), (1e3, 1e3), (1e-3, 1e3)])
def test_near_line_translation_and_scale(scale, shift):
    """A generic configuration (random triangles, points at h = 0.3 ... 0
    from the line) agrees with its scaled and translated copies. The copy
    rounds every coordinate by ``eps (|p| + |shift|)``; relative to the
    point's distance h to the line that moves the visibility by
    ``~eps (S + |shift|) / h`` (x a geometric factor: 16 allowed), and for
    points below the switch (the on-line limit, conditioned like a
    ray-triangle intersection) by ``~eps (S + |shift|) / S``."""
    rng = np.random.default_rng(7)
    light = Light(np.array([-1.0, 0.2, 2.0]), np.array([1.0, -0.3, 2.4]), np.ones(3))
    # triangles about points of the line (inside, before and beyond the light):
    # most of them cross it, some from x's side
    tris = light.point(rng.uniform(-1.0, 2.0, 6))[:, None, :] + rng.normal(0, 0.5, (6, 3, 3))
    perp = np.cross(light.axis, [0.0, 0.0, 1.0])
    perp /= np.linalg.norm(perp)
    hs = np.array([0.3, 1e-2, 1e-3, 1e-5, 1e-7, 1e-9, 1e-12, 0.0])
    t = np.array([-0.7, 0.3, 1.6])
    feet = light.point(t)
    x = (feet[:, None, :] + hs[None, :, None] * perp).reshape(-1, 3)
    h = np.tile(hs, len(t))
    base = exact_visibility(light, x, tris)
    assert ((base > 0) & (base < 1)).any() and (base < 1).sum() >= 6  # the triangles do shade the line
    f = lambda p: p * scale + shift  # noqa: E731
    moved = exact_visibility(Light(f(light.end0), f(light.end1), light.intensity), f(x), f(tris))
    s = np.maximum(np.linalg.norm(x - light.end0, axis=1), np.linalg.norm(x - light.end1, axis=1))
    reach = s + abs(shift) / scale
    cond = np.where(h >= 1e-8 * s, h, s)
    tol = 16 * EPS * reach / cond + 1e-15
    assert np.all(np.abs(moved - base) <= tol), np.c_[h, base, moved - base, tol]


def test_surface_through_the_point_near_the_line_hides_nothing():
    """A surface through x, slanted to the light's line (the light pierces
    the plane x lies on, at 45 degrees), hides nothing from x off the line;
    near and on the line it still does not (its crossing with the line
    through x is x itself), up to rounding."""
    e1 = np.array([1.0, 0.0, -1.0]) / np.sqrt(2)
    e2 = np.array([0.0, 1.0, 0.0])
    for along in (-2.0, 0.3):
        foot = np.array([along, 0.0, 2.0])
        for h in SWEEP:
            x = foot + h * 2.0 * np.array([0.0, 0.6, -0.8])
            tri = np.array([[x - e1 - e2, x + e1 - e2, x + 2 * e2]])
            assert exact_visibility(LINE_LIGHT, x[None], tri)[0] >= 1 - 1e-9, (along, h)
