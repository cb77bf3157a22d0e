"""What the claims need beyond a matrix's cells, written into the store by
``penumbra run`` after the cells (``after_run``):

- **Paired timing** (``paired_timings``): for each ``[timing] pairs``
  entry ``[A, B]`` (or ``[A, B, group]``: that group only) of the matrix,
  every (group, scene, image size) with cells of both methods (every
  setting of A against every setting of B) is built once per method in this process, then the
  renders are timed interleaved, A B A B ... (``bench.timing.interleaved``:
  ``repeats`` calibrated samples each, each sample ≥ 0.2 s of renders), so
  the two see the same machine load and a ratio is taken per pair of
  adjacent samples. One JSON file per pair in ``DIR/paired/``, named by the
  two cells' identities and holding both records' keys: a pair whose cells
  were recomputed (a new key) is timed again; a current one is kept.
- **Hole masks** (``hole_masks``): for a scene with an object named
  ``HIDDEN_OBJECT`` (fig21's blocker that neither end of the light sees),
  exact clipping's visibility with and without that object, and
  ``holes``: the pixels whose surface is the same in both and whose
  visibility the hidden object alone lowers (by more than ``HOLE_MIN``).
  Stored beside the scene's reference file, ``arrays/reference-<k>.holes.npz``
  (the reference's key covers scene, truth and exact clipping's code).

- **Highlight geometry** (``highlight_geometries``): for a scene with a
  polygon light, per pixel the scene object seen (``object_id``, -1 for
  none), its surface point (``position``) and whether the pixel's mirror ray
  (the viewer's direction reflected about the normal) hits the light from
  its emitting side (``mirror``: the light's mirror image, what a perfect
  mirror would show), the same for the light turned in its plane by half the
  angle between its convex corners (``mirror_turned``: the same area and
  place, its corners where its notches or edges were; a highlight that has
  the light's shape matches ``mirror`` better than it), with each object's
  name and Phong exponent. Stored as
  ``arrays/reference-<k>.highlight.npz``.

- **Min-max ratios** (``minimax_ratios``): where the store holds cells of
  ``tanaka_takahashi``, the ``chebyshev-minimax`` study's measurement
  (``bench.studies.chebyshev_minimax.ratio_table``: the method's own azimuth
  integrands fitted at regular samples and at Chebyshev nodes, against the
  Remez minimax of the same degree) at ``MINIMAX_SETTINGS``, in
  ``claims/chebyshev_minimax.json``, keyed by the hash of the code it ran.

All are inputs of ``reports.claims`` (claims 5, 11, 14, 15 and 16); the
report reads them from the store (``read_paired``, ``read_holes``,
``read_highlight_geometry``, ``read_minimax``) and runs nothing: at import
this module loads no method code."""

from __future__ import annotations

import hashlib
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from infra.atomic import npz_bytes, write_bytes, write_json

from . import timing as harness

HIDDEN_OBJECT = "hidden blocker"
HOLE_MIN = 1e-3  # visibility (fraction of the light) the hidden object must take away: not rounding
PAIRED_DIR = "paired"


def _say(message: str) -> None:
    print(f"penumbra: {message}", file=sys.stderr)


def _scene_path(path: str) -> Path:
    from infra.paths import REPO_ROOT  # here, not at the top: the report reads this module's files, no method code

    return REPO_ROOT / path if not Path(path).is_absolute() else Path(path)


def _load(path: str, size):
    """The scene file at ``size``: a matrix cell's int, a record's [w, h], or None (the file's)."""
    from methods.scene_file import load_scene

    scene = load_scene(_scene_path(path))
    if isinstance(size, (list, tuple)):
        return scene.with_resolution(int(size[0]), int(size[1]))
    return scene.with_resolution(size, size) if size else scene


def _records(out: Path) -> list[dict]:
    from results.store import read_store

    return read_store(out).records


# --- paired timing ------------------------------------------------------------------------------------------------


def pair_file(out: Path, identity_a: str, identity_b: str) -> Path:
    name = hashlib.sha256(json.dumps([identity_a, identity_b]).encode()).hexdigest()[:24]
    return out / PAIRED_DIR / f"{name}.json"


def _time_pair(ca, cb, repeats: int, min_seconds: float | None = None) -> dict:
    from methods.run import build_method, render_method

    from .tasks import prepared_scene

    scene = _load(ca.scene_path, ca.image_size)
    prepared = prepared_scene(scene)
    runs, built = {}, {}
    for tag, c in (("a", ca), ("b", cb)):
        method, _, _, reason = build_method(c.method, prepared, dict(c.build_params))
        if method is None:
            raise ValueError(f"{c.label()}: {reason}")
        built[tag] = (method, dict(c.render_params))
    for tag in ("a", "b"):
        method, params = built[tag]
        runs[tag] = (lambda m=method, p=params: render_method(m, prepared, dict(p)))
    sampled = harness.interleaved(runs, repeats, harness.min_sample_seconds(min_seconds))
    out = {}
    for tag, s in sampled.items():
        stages = harness.stage_summaries(s)
        vis = next((st for st in stages if st["name"] == "rendering"), None)
        has_shading = any(st["name"] == "shading" for st in stages)
        out[tag] = {"render_samples": harness.total_samples(stages),
                    "visibility_samples": vis["samples"] if vis and has_shading else [],
                    "iterations": s.iterations}
    return out


def paired_timings(matrix, out: Path, force: bool = False) -> int:
    """Time every pair the matrix asks for (see the module); returns how
    many pairs were timed now."""
    pairs = getattr(matrix, "pairs", ()) or ()
    if not pairs:
        return 0
    from .runner import cell_identity

    by_identity = None  # the store's records, read once a pair has cells of both methods
    timed = 0
    for a_name, b_name, *only in pairs:
        keyed: dict[tuple, dict[str, list]] = {}
        for c in matrix.cells:
            if c.method in (a_name, b_name) and (not only or c.group == only[0]):
                keyed.setdefault((c.group, c.scene_path, c.image_size), {}).setdefault(c.method, []).append(c)
        for (group, scene_path, size), methods in sorted(keyed.items(), key=lambda kv: repr(kv[0])):
            for ca in methods.get(a_name, []):
                for cb in methods.get(b_name, []):
                    if by_identity is None:
                        by_identity = {r["identity"]: r for r in _records(out)}
                    ia, ib = cell_identity(ca, matrix), cell_identity(cb, matrix)
                    ra, rb = by_identity.get(ia), by_identity.get(ib)
                    if ra is None or rb is None or ra.get("reason") or rb.get("reason") or ra.get("failure") \
                            or rb.get("failure"):
                        continue  # the pair compares two scored cells
                    path = pair_file(out, ia, ib)
                    if not force and path.is_file():
                        try:
                            old = json.loads(path.read_text())
                            if old.get("key_a") == ra["key"] and old.get("key_b") == rb["key"]:
                                continue
                        except (OSError, ValueError):
                            pass
                    t0 = time.perf_counter()
                    result = _time_pair(ca, cb, matrix.repeats, matrix.min_sample_seconds)
                    write_json(path, {
                        "format": 1, "group": group, "scene": ra["scene"], "image_size": ra["image_size"],
                        "identity_a": ia, "identity_b": ib, "key_a": ra["key"], "key_b": rb["key"],
                        "method_a": ca.method, "method_b": cb.method, "params_a": ra["params"], "params_b": rb["params"],
                        "a": result["a"], "b": result["b"], "order": "a b a b ...",
                        "min_sample_seconds": harness.min_sample_seconds(matrix.min_sample_seconds), "samples": matrix.repeats,
                        "seconds": time.perf_counter() - t0, "created": time.strftime("%Y-%m-%dT%H:%M:%S")})
                    timed += 1
    return timed


def read_paired(out: Path, records: list[dict] | None = None) -> list[dict]:
    """The store's paired timings whose two cells' records are current
    (their keys match); [] where there are none. ``records``: the store's
    valid records where the caller has read them already
    (``results.store.read_store(out).records``; read here otherwise)."""
    folder = Path(out) / PAIRED_DIR
    if not folder.is_dir():
        return []
    keys = {r["identity"]: r.get("key") for r in (_records(Path(out)) if records is None else records)}
    found = []
    for p in sorted(folder.glob("*.json")):
        try:
            d = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and keys.get(d.get("identity_a")) == d.get("key_a") and \
                keys.get(d.get("identity_b")) == d.get("key_b"):
            found.append(d)
    return found


# --- hole masks ---------------------------------------------------------------------------------------------------


def holes_path(out: Path, reference_file: str) -> Path:
    p = Path(reference_file)
    return Path(out) / p.with_name(p.stem + ".holes.npz")


def _has_hidden(scene_path: str) -> dict | None:
    try:
        data = tomllib.loads(_scene_path(scene_path).read_text())
    except (OSError, ValueError):
        return None
    if any(isinstance(o, dict) and o.get("name") == HIDDEN_OBJECT for o in data.get("objects", [])):
        return data
    return None


def hole_mask(scene_path: str, size) -> dict:
    """Exact visibility of the scene with and without ``HIDDEN_OBJECT`` and
    the mask of the pixels it alone shadows (see the module)."""
    from methods.run import prepare, run_method
    from methods.scene_file import scene_from_dict

    path = _scene_path(scene_path)
    data = _has_hidden(scene_path)
    without = dict(data, objects=[o for o in data["objects"] if o.get("name") != HIDDEN_OBJECT])
    images = []
    first = _load(scene_path, size)
    second = scene_from_dict(without, str(path), path.parent, path.stem)
    second = second.with_resolution(first.camera.width, first.camera.height)
    for scene in (first, second):
        images.append(run_method("exact", prepare(scene)).images)
    with_, wo = images
    extent = float(np.nanmax(np.abs(with_["position"][with_["valid"]]))) if with_["valid"].any() else 1.0
    same = with_["valid"] & wo["valid"] & \
        (np.linalg.norm(with_["position"] - wo["position"], axis=-1) <= 1e-6 * max(extent, 1.0))
    holes = same & (wo["visibility"] - with_["visibility"] > HOLE_MIN)
    return {"holes": holes, "visibility_with": with_["visibility"].astype(np.float32),
            "visibility_without": wo["visibility"].astype(np.float32), "same_surface": same}


def _beside_references(out: Path, force: bool, wanted, path_of, compute, keys=()) -> int:
    """Write ``compute(scene_path, image_size)`` beside each recorded reference file (once per file) whose
    scene is ``wanted``, at ``path_of(out, reference_file)``; a file already there is kept unless ``force``
    or it lacks one of ``keys`` (written by an older version). Returns how many were written."""
    done, written = set(), 0
    for r in _records(out):
        ref = (r.get("reference_arrays") or {}).get("file")
        if not ref or ref in done or not wanted(r["scene_path"]):
            continue
        done.add(ref)
        path = path_of(out, ref)
        if path.is_file() and not force and _has_keys(path, keys):
            continue
        write_bytes(path, npz_bytes(compute(r["scene_path"], r["image_size"])))
        written += 1
    return written


def _has_keys(path: Path, keys) -> bool:
    try:
        with np.load(path) as z:
            return set(keys) <= set(z.files)
    except (OSError, ValueError):
        return False


def hole_masks(out: Path, force: bool = False) -> int:
    """Write the hole mask of every recorded scene that has a hidden object
    beside its reference file; returns how many were written."""
    return _beside_references(out, force, lambda path: _has_hidden(path) is not None, holes_path, hole_mask)


def read_holes(out: Path, reference_file: str) -> np.ndarray | None:
    path = holes_path(out, reference_file)
    try:
        with np.load(path) as z:
            return np.asarray(z["holes"], bool)
    except (OSError, ValueError, KeyError):
        return None


def highlight_path(out: Path, reference_file: str) -> Path:
    p = Path(reference_file)
    return Path(out) / p.with_name(p.stem + ".highlight.npz")


def _mirror_hits(light, x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Whether the rays ``x + t r`` (t > 0) meet the light polygon from its emitting side: a crossing-number
    test in the polygon's plane (even-odd: a simple polygon needs no more)."""
    from methods.polygon_light import plane_frame

    origin, u, w = plane_frame(light.vertices)
    normal = np.cross(u, w)
    along = r @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((origin - x) @ normal) / along
    hit = np.isfinite(t) & (t > 0)
    q = x + np.where(hit, t, 0.0)[:, None] * r
    qu, qw = (q - origin) @ u, (q - origin) @ w
    poly = np.stack([(light.vertices - origin) @ u, (light.vertices - origin) @ w], axis=1)
    inside = np.zeros(len(x), dtype=bool)
    for (au, aw), (bu, bw) in zip(poly, np.roll(poly, -1, axis=0)):
        crosses = (aw > qw) != (bw > qw)
        with np.errstate(divide="ignore", invalid="ignore"):
            at = au + (qw - aw) * (bu - au) / (bw - aw)
        inside ^= crosses & (qu < at)
    return hit & inside & light.emits(x - q)


def convex_corners(light) -> int:
    """How many of a polygon light's corners are convex (a pentagon's 5; a 5-pointed star's 5 points, not its
    notches)."""
    from methods.polygon_light import planar_coordinates

    p = planar_coordinates(light.vertices)
    before, after = p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p
    turn = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    return int(np.count_nonzero(turn * np.sign(turn.sum()) > 0))


def turned(light, angle: float):
    """The polygon light turned by ``angle`` (radians) in its own plane about its centroid."""
    from methods.polygon_light import PolygonLight

    c, n = light.centroid, light.normal
    d = light.vertices - c
    d = d * np.cos(angle) + np.cross(n, d) * np.sin(angle) + np.outer(d @ n, n) * (1 - np.cos(angle))
    return PolygonLight(c + d, light.radiance.copy(), light.sides)


def highlight_geometry(scene_path: str, size) -> dict:
    """What claims 15 and 16 compare a polygon-lit image with (see the module)."""
    from methods.run import prepare

    scene = _load(scene_path, size)
    gb = prepare(scene).gbuffer
    first = np.array([o.first_triangle for o in scene.objects])
    obj = np.searchsorted(first, gb.triangle, side="right") - 1
    r = 2.0 * np.einsum("ij,ij->i", gb.normal, gb.view)[:, None] * gb.normal - gb.view
    exponents = [float(scene.materials[int(scene.material_index[o.first_triangle])].n) for o in scene.objects]
    turn = np.pi / max(1, convex_corners(scene.light))
    return {"object_id": gb.image(obj.astype(np.int32), fill=-1), "position": gb.image(gb.position.astype(np.float32)),
            "mirror": gb.image(_mirror_hits(scene.light, gb.position, r)),
            "mirror_turned": gb.image(_mirror_hits(turned(scene.light, turn), gb.position, r)),
            "turn_degrees": np.array(np.degrees(turn)),
            "object_names": np.array([o.name for o in scene.objects]), "object_exponents": np.array(exponents)}


def highlight_geometries(out: Path, force: bool = False) -> int:
    """Write the highlight geometry of every recorded polygon-light scene beside its reference file."""
    from methods.scene_file import light_kind_of

    return _beside_references(out, force, lambda path: light_kind_of(_scene_path(path)) == "polygon",
                              highlight_path, highlight_geometry, keys=("mirror", "mirror_turned"))


def read_highlight_geometry(out: Path, reference_file: str) -> dict | None:
    try:
        with np.load(highlight_path(out, reference_file)) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError):
        return None


MINIMAX_METHOD = "tanaka_takahashi"
# claim 14's measurement: three exponents, the degrees a user sweeps, the 4 brightest highlight points each
MINIMAX_SETTINGS = {"exponents": [10.0, 100.0, 1000.0], "degrees": [2, 4, 8, 16, 32], "pixels": 4, "image_size": 32}
MINIMAX_CODE = ("bench.studies.chebyshev_minimax", "methods.kernels.polygon_specular")


def minimax_path(out: Path) -> Path:
    return Path(out) / "claims" / "chebyshev_minimax.json"


def minimax_ratios(out: Path, force: bool = False) -> int:
    """Write the min-max ratios (see the module) where the store has cells of ``MINIMAX_METHOD``; 1 if
    written, 0 if current or not needed."""
    from infra.code_hash import code_hash

    if not any(r.get("method") == MINIMAX_METHOD and not r.get("reason") for r in _records(out)):
        return 0
    key = code_hash(list(MINIMAX_CODE))[0]
    path = minimax_path(out)
    current = read_minimax(out)
    if current is not None and current.get("code") == key and current.get("settings") == MINIMAX_SETTINGS \
            and not force:
        return 0
    from .studies import StudyError
    from .studies.chebyshev_minimax import ratio_table

    try:
        table, _, used = ratio_table(**MINIMAX_SETTINGS)
    except StudyError as exc:
        _say(f"{out}: min-max ratios not measured: {exc}")
        return 0
    write_json(path, {"code": key, "settings": MINIMAX_SETTINGS, "pieces": {str(k): v for k, v in used.items()},
                      "table": json.loads(table.to_json(orient="records"))})
    return 1


def read_minimax(out: Path) -> dict | None:
    try:
        data = json.loads(minimax_path(out).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("table"), list) else None


def after_run(matrix, out: Path, force: bool = False) -> None:
    """Every pass, named on stderr when it did something."""
    n = hole_masks(out, force)
    if n:
        _say(f"{out}: {n} hole mask(s) (exact visibility with and without the {HIDDEN_OBJECT!r})")
    n = highlight_geometries(out, force)
    if n:
        _say(f"{out}: {n} highlight geometry file(s) (objects and the light's mirror image per pixel)")
    t0 = time.perf_counter()
    if minimax_ratios(out, force):
        _say(f"{out}: min-max ratios of {MINIMAX_METHOD}'s Chebyshev fits in {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    n = paired_timings(matrix, out, force)
    if n:
        _say(f"{out}: {n} pair(s) of cells timed interleaved in {time.perf_counter() - t0:.1f} s")
