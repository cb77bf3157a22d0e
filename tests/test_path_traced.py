"""Mitsuba path tracing as a method: the truth's estimator at low spp,
unbiased, converging, and on a seed stream apart from the truth's."""

import numpy as np

from methods.run import prepare, run_method
from methods.scene_file import load_scene
from reference.truth import render_truth
from conftest import SCENES


def _prepared(size=32):
    return prepare(load_scene(SCENES / "fig15.toml").with_resolution(size, size))


def test_path_traced_converges_to_exact_like_one_over_spp():
    """Stratified sampling of a 1-D integral with jumps: the error falls at
    least like spp^-1/2 (measured nearer spp^-1). 16x the samples must cut
    the visibility RMSE by more than 3x (spp^-1/2 would give 4x; 3x leaves
    room for the noise of one render)."""
    prepared = _prepared()
    exact = run_method("exact", prepared).images
    err = {}
    for spp in (4, 64):
        out = run_method("path_traced", prepared, {"spp": spp}).images
        err[spp] = np.sqrt(np.mean((out["visibility"] - exact["visibility"])[exact["valid"]] ** 2))
    assert err[64] * 3 < err[4], err


def test_path_traced_is_unbiased_over_seeds():
    """The mean of 16 renders at spp = 4 agrees with exact clipping over the
    image within 4 standard errors of that mean (from the renders' spread)."""
    prepared = _prepared(24)
    exact = run_method("exact", prepared).images
    valid = exact["valid"]
    renders = np.array([run_method("path_traced", prepared, {"spp": 4, "seed": s}).images["radiance"][valid]
                        for s in range(16)], dtype=np.float64)
    per_render = renders.mean(axis=(1, 2))  # image mean of each render
    ref = float(np.asarray(exact["radiance"][valid], dtype=np.float64).mean())
    se = per_render.std(ddof=1) / np.sqrt(len(per_render))
    assert abs(per_render.mean() - ref) <= 4 * se + 1e-7 * abs(ref), (per_render.mean(), ref, se)


def test_path_traced_noise_is_independent_of_the_truths():
    """Same seed number, same spp: the method's errors and the truth's
    errors against exact are uncorrelated (their streams are hashed apart)."""
    prepared = _prepared()
    scene = prepared.scene
    exact = run_method("exact", prepared).images
    valid = exact["valid"]
    pt = run_method("path_traced", prepared, {"spp": 32, "seed": 0}).images["visibility"][valid] \
        - exact["visibility"][valid]
    tr = render_truth(scene, 32, 0, batches=1).mean["visibility"][valid] - exact["visibility"][valid]
    noisy = (np.abs(pt) > 0) | (np.abs(tr) > 0)
    corr = np.corrcoef(pt[noisy], tr[noisy])[0, 1]
    assert abs(corr) < 0.2, corr


def test_path_traced_times_its_compilation_in_the_cold_run():
    from methods.run import build_method, render_method

    prepared = _prepared(16)
    method, render_params, build_records, reason = build_method("path_traced", prepared, {"spp": 2})
    assert reason is None and [r.name for r in build_records] == ["mitsuba scene"]
    _, cold = render_method(method, prepared, render_params)
    _, warm = render_method(method, prepared, render_params)
    assert cold[0].name == warm[0].name == "rendering" and cold[0].detail["samples"] == 2 * prepared.gbuffer.count


def test_path_traced_renders_polygon_lights_and_converges_to_the_reference():
    """The truth's polygon estimator at low spp (reference.polygon_truth, one replicate): its RMSE against
    polygon_exact falls with spp at least as N^-1/2 does (64x the samples: >= 8x less error, with margin for
    the RMSE's own noise over ~1000 pixels it is measured on: asked for 4x)."""
    prepared = prepare(load_scene(SCENES / "polygon" / "fig03.toml").with_resolution(32, 32))
    exact = run_method("polygon_exact", prepared).images["radiance"]
    rmse = {spp: float(np.sqrt(np.mean((run_method("path_traced", prepared, {"spp": spp}).images["radiance"]
                                        - exact) ** 2))) for spp in (16, 1024)}
    assert rmse[1024] < rmse[16] / 4, rmse
