"""``shadow_maps.fit_frame`` (its sums and extremes in Dr.Jit kernels, ``kernels.depth_maps.frame_sums``
and ``frame_extents``) against the numpy formulation it replaced, kept here as the oracle: the same
frame to float64 rounding (the mean's sum is taken in another order, so not bit for bit; min and max
are exact) on the report's and the stress scenes, with the PSM's occluders, and on the degenerate
inputs (no points, every point behind one end, every point on the light's line)."""

import glob

import numpy as np
import pytest

from conftest import REPO, SCENES
from methods.run import prepare
from methods.scene_file import load_scene
from methods.shadow_maps import MAX_TAN, MIN_DEPTH, PAD_CELLS, fit_frame


def numpy_frame(light, points, resolution, occluders=None):
    """The numpy fit_frame before the kernels (``w``, ``e``, ``x_range``, ``y_range``)."""
    u = light.axis
    centre = 0.5 * (light.end0 + light.end1)
    rel = points - centre
    perp = rel - (rel @ u)[:, None] * u
    norms = np.linalg.norm(perp, axis=1)
    mean = (perp / np.maximum(norms, 1e-300)[:, None]).mean(axis=0) if len(points) else np.zeros(3)
    if np.linalg.norm(mean) < 1e-9:
        a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        mean = np.cross(u, a)
    w = mean / np.linalg.norm(mean)
    e = np.cross(w, u)
    xs, ys, points_depth = [], [], None
    for end in (light.end0, light.end1):
        q = points - end
        depth = q @ w
        points_depth = depth if points_depth is None else points_depth
        ok = depth > MIN_DEPTH * light.length
        q, depth = q[ok], depth[ok]
        x, y = (q @ u) / depth, (q @ e) / depth
        keep = (np.abs(x) <= MAX_TAN) & (np.abs(y) <= MAX_TAN)
        xs.append(x[keep])
        ys.append(y[keep])
    if occluders is not None and len(occluders) and all(len(v) for v in xs):
        depth = (occluders - light.end0) @ w
        ahead = depth > MIN_DEPTH * light.length
        q = occluders[ahead]
        nearer = depth[ahead] < max(float(points_depth.max()), 0.0)
        x0 = ((q - light.end0) @ u) / depth[ahead]
        x1 = ((q - light.end1) @ u) / depth[ahead]
        xs.append(np.clip(x0[nearer & (x1 <= xs[1].max())], -MAX_TAN, MAX_TAN))
        xs.append(np.clip(x1[nearer & (x0 >= xs[0].min())], -MAX_TAN, MAX_TAN))
    x, y = np.concatenate(xs), np.concatenate(ys)
    if x.size == 0 or y.size == 0:
        x = y = np.array([-1.0, 1.0])
    pad_x = PAD_CELLS * (x.max() - x.min() + 1e-12) / max(resolution - 2 * PAD_CELLS, 1.0)
    pad_y = PAD_CELLS * (y.max() - y.min() + 1e-12) / max(resolution - 2 * PAD_CELLS, 1.0)
    return w, e, (x.min() - pad_x, x.max() + pad_x), (y.min() - pad_y, y.max() + pad_y)


def _close(frame, expect, rtol=1e-12):
    w, e, xr, yr = expect
    scale = max(1.0, np.abs(np.concatenate([xr, yr])).max())
    assert np.allclose(frame.w, w, rtol=0, atol=1e-13) and np.allclose(frame.e, e, rtol=0, atol=1e-13)
    assert np.allclose(frame.x_range, xr, rtol=0, atol=rtol * scale)
    assert np.allclose(frame.y_range, yr, rtol=0, atol=rtol * scale)


SCENE_FILES = sorted(glob.glob(str(SCENES / "*.toml")) + glob.glob(str(SCENES / "stress" / "*.toml")))


@pytest.mark.parametrize("path", SCENE_FILES, ids=lambda p: p.split("scenes/")[-1])
def test_the_frame_is_the_numpy_one_to_rounding(path):
    scene = load_scene(path)
    if scene.light_kind != "line":
        pytest.skip("a polygon light has no line to fit a frame to")
    points = prepare(scene.with_resolution(40, 40)).gbuffer.position
    for occluders in (None, scene.triangles.reshape(-1, 3)):
        _close(fit_frame(scene.light, points, 300, occluders), numpy_frame(scene.light, points, 300, occluders))


def test_degenerate_point_sets_give_the_numpy_frame():
    scene = load_scene(SCENES / "fig15.toml")
    light = scene.light
    on_line = light.end0 + np.linspace(-1.0, 2.0, 7)[:, None] * (light.end1 - light.end0)
    behind = np.array([light.end0 - 3.0 * (light.end1 - light.end0)])  # on the line's extension, depth 0
    for points in (np.zeros((0, 3)), on_line, behind):
        _close(fit_frame(light, points, 64), numpy_frame(light, points, 64))
    frame = fit_frame(light, np.zeros((0, 3)), 64)
    assert frame.x_range[0] < -1.0 and frame.x_range[1] > 1.0  # no point: the default [-1, 1] and its pad
