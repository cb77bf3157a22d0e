"""``penumbra stability``: every method on every stiff or extreme case
(scenes/stress/, plus transformed copies of a report scene), a table of
case x method -> passed / failed / not applicable, with the measured error
and the count of non-finite outputs.

The correct result of each case is stated with it: exact clipping on the
same scene (for analytic methods to rounding, for approximations within the
case's tolerance), a closed form, or an invariance. Non-finite output fails
any case."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from infra.paths import REPO_ROOT
from methods.registry import available, get_method
from methods.run import prepare, run_method
from methods.scene_file import load_scene

from infra.atomic import write_bytes, write_json
from infra.progress import Progress

STRESS = REPO_ROOT / "scenes" / "stress"
ANALYTIC_TOL = 1e-6  # visibility, and relative radiance, for exact-class methods
TRANSFORMS = (("translate 1e3", 1.0, (1e3, -1e3, 1e3)), ("translate 1e4", 1.0, (1e4, 1e4, -1e4)),
              ("scale 1e-3", 1e-3, (0.0, 0.0, 0.0)), ("scale 1e3", 1e3, (0.0, 0.0, 0.0)))


@dataclass
class Case:
    number: str
    name: str
    statement: str  # the correct result
    scene: str  # file in scenes/stress/ or a report scene
    kind: str  # "exact" | "closed_form" | "transform" | "applicability"
    tol_vis: float = 0.05  # mean |visibility error| allowed to approximate methods
    tol_rad: float = 0.05  # mean |radiance error| / mean radiance allowed to approximate methods
    expected: Callable | None = None  # closed form: (scene, gbuffer) -> irradiance per point
    transform: tuple | None = None
    contact: tuple | None = None  # (x0, x1, y0, y1) of a footprint on z = 0: measure the contact-shadow gap
    size: int | None = None  # image size override
    # closed form: the largest relative irradiance error allowed to approximate methods (None: 1e-6, as analytic)
    tol_closed_approx: float | None = None


def _long_light(scene, gb):
    # infinite line along x at height H: E = pi I H / (2 h^2), h the distance to the line
    light = scene.light
    x = gb.position
    h2 = (x[:, 1] - light.end0[1]) ** 2 + (x[:, 2] - light.end0[2]) ** 2
    return np.pi * light.intensity[0] * (light.end0[2] - x[:, 2]) / (2 * h2)


def _unshadowed(scene, gb):
    # the closed form of the unoccluded line light (the report's integral over the whole light, horizon applied)
    from methods.segments import Segments
    from methods.shading import shade_segments

    return shade_segments(scene, gb, Segments.full(gb.count)).irradiance[:, 0]


def _short_light(scene, gb):
    light = scene.light
    c = 0.5 * (light.end0 + light.end1)
    d = c - gb.position
    dist = np.linalg.norm(d, axis=1)
    w = d / dist[:, None]
    sin_phi = np.linalg.norm(np.cross(w, light.axis), axis=1)
    return light.intensity[0] * light.length * sin_phi * np.maximum(np.einsum("ij,ij->i", w, gb.normal), 0) / dist ** 2


CASES = [
    Case("1", "knife edge perpendicular to the light", "equals exact clipping (linear penumbra)", "knife_perpendicular", "exact"),
    Case("2", "knife edge parallel to the light", "equals exact clipping (a hard step)", "knife_parallel", "exact"),
    Case("3", "small blocker under the centre", "equals exact clipping", "small_blocker_centre", "exact"),
    Case("4", "open plane at 85-89.9 degrees", "no acne: equals exact clipping (unshadowed)", "grazing_open_plane",
         "exact", tol_vis=0.02, tol_rad=0.02),
    Case("5", "box resting on the plane", "equals exact clipping; the contact shadow reaches the contact line "
         "(light leaking next to the box no wider than 1 map cell)", "box_on_plane", "exact",
         contact=(-0.3, 0.3, -0.3, 0.3), size=256),
    *[Case("6", f"scene {label}", "same image as the original (radiance x scale), to 1e-4 relative for analytic "
           "methods and the case tolerance for approximations", "fig15", "transform", tol_rad=0.02,
           transform=(label, k, t)) for label, k, t in TRANSFORMS],
    Case("7", "receiver within one depth step", "equals exact clipping", "near_receiver", "exact"),
    Case("8", "very long light", "irradiance equals the infinite-line limit pi I H / (2 h^2) to 1e-6",
         "long_light", "closed_form", expected=_long_light),
    Case("9", "light length 1e-6 at fixed power", "irradiance equals the point-light value to 1e-6",
         "short_light", "closed_form", expected=_short_light),
    Case("10", "points 1e-3 from the light's line", "finite, equals exact clipping's closed form", "near_line",
         "exact"),
    Case("11", "light in the tangent plane", "irradiance exactly 0, no NaN", "light_in_plane", "closed_form",
         expected=lambda scene, gb: np.zeros(gb.count)),
    Case("11", "light through the horizon", "equals exact clipping, finite", "light_through_horizon", "exact"),
    Case("12", "Phong 1e6 across a shadow edge, grazing view", "equals exact clipping, finite", "stiff_highlight",
         "exact", tol_rad=0.1),
    Case("13", "crossed critical points, nested blockers", "equals exact clipping", "crossed_nested", "exact"),
    Case("14", "critical line parallel to the point's line", "equals exact clipping, no division by zero",
         "parallel_critical_line", "exact"),
    Case("15", "slivers, shared edges, coplanar blockers", "equals exact clipping; no light through cracks",
         "slivers_and_cracks", "exact"),
    Case("16", "curved surface and a light whose ends see different objects", "methods that do not apply say so",
         "curved_long_light", "applicability"),
    Case("16", "a light whose end maps see different objects", "methods that do not apply say so",
         "long_light_posts", "applicability"),
    Case("17", "overlapping blockers at different depths", "equals exact clipping (one average blocker "
         "depth, as PCSS takes, is wrong for both)", "crossed_depths", "exact"),
    Case("18", "tube flush in a ceiling, inside a baffle, along a fin's edge", "surfaces holding the light hide "
         "nothing: irradiance equals the unshadowed closed form to 1e-6 (approximations: to their quadrature, 5e-2; "
         "a false shadow is an error of 1)", "flush_tube", "closed_form", expected=_unshadowed,
         tol_closed_approx=0.05),
    Case("18", "the flush tube over a blocker", "equals exact clipping (only the blocker shades)",
         "flush_tube_blocker", "exact"),
]


def _scene(case: Case):
    path = STRESS / f"{case.scene}.toml"
    if not path.is_file():
        path = REPO_ROOT / "scenes" / f"{case.scene}.toml"
    scene = load_scene(path)
    if case.kind == "transform":
        scene = scene.with_resolution(48, 48)
    if case.size:
        scene = scene.with_resolution(case.size, case.size)
    return scene


def contact_gap(case: Case, prepared, test: dict, ref: dict) -> float:
    """Width of the strip next to the footprint where the method lets through
    light that exact clipping blocks (peter-panning): the largest distance
    from the footprint of floor pixels in the first run of distance bins
    (one pixel wide) whose mean leak exceeds 0.05 of the light."""
    x0, x1, y0, y1 = case.contact
    gb = prepared.gbuffer
    p = gb.position
    floor = np.abs(p[:, 2]) < 1e-9
    dx = np.maximum(np.maximum(x0 - p[:, 0], p[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - p[:, 1], p[:, 1] - y1), 0.0)
    dist = np.hypot(dx, dy)
    shadowed = ref["visibility"].reshape(-1)[gb.pixel] < 0.95
    leak = test["visibility"].reshape(-1)[gb.pixel] - ref["visibility"].reshape(-1)[gb.pixel]
    near = floor & shadowed & (dist > 0)
    if not near.any():
        return 0.0
    pixel = prepared.scene.scale / prepared.scene.camera.width  # about one pixel's footprint
    bins = np.floor(dist[near] / pixel).astype(int)
    gap = 0.0
    for b in range(0, 20):  # over distance bins, not pixels
        sel = bins == b
        if not sel.any() or leak[near][sel].mean() <= 0.05:
            break
        gap = (b + 1) * pixel
    return gap


def _nonfinite(images) -> int:
    return int(sum((~np.isfinite(images[k][images["valid"]])).sum() for k in ("radiance", "irradiance", "visibility")))


def _errors(test, ref):
    valid = test["valid"] & ref["valid"]
    vis = float(np.abs(test["visibility"] - ref["visibility"])[valid].mean())
    scale = max(float(np.abs(ref["radiance"][valid]).mean()), 1e-300)
    rad = float(np.abs(test["radiance"] - ref["radiance"])[valid].mean() / scale)
    return vis, rad


def run_case(case: Case, methods: list[str], cache: dict) -> list[dict]:
    scene = _scene(case)
    key = (case.scene, case.kind == "transform")
    if key not in cache:
        prepared = prepare(scene)
        cache[key] = (prepared, run_method("exact", prepared).images)
    prepared, exact = cache[key]
    rows = []
    for name in methods:
        cls = get_method(name)
        row = {"case": case.number, "name": case.name, "method": name, "statement": case.statement}
        if case.kind == "transform":
            label, k, t = case.transform
            base = run_method(name, prepared)
            moved = run_method(name, prepare(scene.transformed(scale=k, translate=t)))
            test = dict(moved.images)
            test["radiance"] = test["radiance"] * k
            test["irradiance"] = test["irradiance"] * k
            nonfinite = _nonfinite(moved.images)
            vis, rad = _errors(test, base.images)
            tol_vis, tol_rad = (1e-2, 1e-4) if cls.analytic else (case.tol_vis, case.tol_rad)
            row.update(error_vis=vis, error_rad=rad, nonfinite=nonfinite,
                       status="passed" if nonfinite == 0 and vis <= tol_vis and rad <= tol_rad else "failed")
            rows.append(row)
            continue
        result = run_method(name, prepared)
        if result.images is None:
            row.update(status="not applicable", reason=result.reason, nonfinite=0)
            rows.append(row)
            continue
        nonfinite = _nonfinite(result.images)
        if case.kind == "closed_form":
            gb = prepared.gbuffer
            want = case.expected(prepared.scene, gb)
            got = result.images["irradiance"][..., 0].reshape(-1)[gb.pixel].astype(np.float64)
            # relative per pixel, the denominator floored at 1e-6 of the peak: the images are float32, and
            # where the closed form is 0 up to rounding (a surface holding the light) its relative error is noise
            floor = 1e-6 * float(np.abs(want).max())
            err = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), floor))) if np.any(want) else \
                float(np.max(np.abs(got)))
            tol = case.tol_closed_approx if case.tol_closed_approx is not None and not cls.analytic else 1e-6
            row.update(error_rad=err, nonfinite=nonfinite,
                       status="passed" if nonfinite == 0 and err <= tol else "failed")
        else:
            vis, rad = _errors(result.images, exact)
            tol_vis, tol_rad = (ANALYTIC_TOL, ANALYTIC_TOL) if cls.analytic else (case.tol_vis, case.tol_rad)
            ok = nonfinite == 0 and vis <= tol_vis and rad <= tol_rad
            if case.contact:
                gap = contact_gap(case, prepared, result.images, exact)
                texel = result.info.get("texel_size", 0.0)
                row.update(contact_gap=gap, texel=texel)
                ok = ok and gap <= max(texel, 0.0) + 1e-12
                row["note"] = f"contact gap {gap:.3g} (one map cell {texel:.3g})"
            row.update(error_vis=vis, error_rad=rad, nonfinite=nonfinite, status="passed" if ok else "failed")
            if case.kind == "applicability" and result.warnings:
                row.update(status="not applicable", reason=result.warnings[0])
        if result.info.get("shadow_work"):
            row["note"] = result.info["shadow_work"]
        if case.kind == "applicability" and result.warnings and row.get("status") == "not applicable":
            row["reason"] = " / ".join(result.warnings)
        rows.append(row)
    return rows


def run_stability(methods: list[str] | None = None, out: Path | None = None) -> list[dict]:
    methods = methods or list(available("line"))
    for m in methods:
        get_method(m)
    rows, cache = [], {}
    progress = Progress(len(CASES), label="stability", unit="cases")
    for i, case in enumerate(CASES):
        progress.update(i, item=f"{case.number} {case.name}")
        rows.extend(run_case(case, methods, cache))
    progress.update(len(CASES))
    progress.close()
    if out:
        out = Path(out)
        write_json(out / "stability.json", rows)
        write_bytes(out / "stability.md", table_markdown(rows).encode())
    return rows


def table_markdown(rows: list[dict]) -> str:
    lines = ["| case | what | correct result | method | status | visibility error | radiance error | "
             "non-finite | note |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fmt = lambda v: "" if v is None else f"{v:.2e}"  # noqa: E731
        note = r.get("reason") or r.get("note") or ""
        lines.append(f"| {r['case']} | {r['name']} | {r['statement']} | {r['method']} | {r['status']} | "
                     f"{fmt(r.get('error_vis'))} | {fmt(r.get('error_rad'))} | {r.get('nonfinite', 0)} | "
                     f"{note[:120]} |")
    return "\n".join(lines) + "\n"
