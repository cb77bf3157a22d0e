"""Benchmark matrix files (TOML): scenes x image sizes x methods x parameter
sweeps, with the truth's settings and the number of timing repeats.

    name = "smoke"
    [truth]
    spp = 256                 # 0: no Mitsuba truth (errors against exact only)
    seed = 0
    estimator = "stratified"  # or "independent" (reference.truth)
    [timing]
    repeats = 3               # timed samples (bench.timing: each >= 0.2 s of runs); one cold run and a
                              # warm-up apart
    min_sample_seconds = 0.2  # optional: the shortest sample (PENUMBRA_MIN_SAMPLE_SECONDS overrides it)
    pairs = [["polygonal_shadow_map", "light_buffer"]]  # optional: per (group, scene, size) these two
                              # methods' renders timed interleaved after the run (bench.claim_inputs);
                              # a third item names the only group paired

    [[group]]
    name = "all methods"
    scenes = ["fig15"]        # a name in scenes/, or a path relative to the repository
    image_sizes = [64]        # square sizes; omitted: the scene file's own
    truth_spp = 0             # optional: this group's truth spp (0: none, errors against exact only)
    [group.methods.point_sampling]
    points = [1, 4, 16]       # a list sweeps, a value fixes

A method's parameters are split into build and render ones: cells that
differ only in render parameters share one build."""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from methods import limits
from infra.paths import REPO_ROOT

MATRICES = REPO_ROOT / "bench" / "matrices"
MAX_SIZE = math.isqrt(limits.MAX_PIXELS)  # square image sizes: 4096
MAX_REPEATS = 1000  # a median of more warm runs says nothing new; a typo should not run for days


class MatrixError(ValueError):
    def __init__(self, source: str, key: str, message: str):
        super().__init__(f"{source}: {key}: {message}")


@dataclass(frozen=True)
class Cell:
    group: str
    scene_path: str
    image_size: int | None
    method: str
    build_params: tuple  # sorted (key, value) pairs
    render_params: tuple
    truth_spp: int | None = None  # the group's override of the matrix's truth spp (0: none)
    given: tuple = ()  # the parameters as the matrix file sets them (defaults left out)

    def spp_or(self, default: int) -> int:
        return default if self.truth_spp is None else self.truth_spp

    @property
    def params(self) -> dict:
        return dict(self.build_params + self.render_params)

    def label(self) -> str:
        ps = ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))
        size = f"@{self.image_size}" if self.image_size else ""
        return f"{Path(self.scene_path).stem}{size} {self.method}{'(' + ps + ')' if ps else ''}"


@dataclass
class Matrix:
    name: str
    source: str
    spp: int
    seed: int
    repeats: int
    cells: list[Cell] = field(default_factory=list)
    description: str = ""
    estimator: str = "stratified"  # the truth's (reference.truth.ESTIMATORS)
    pairs: tuple = ()  # [timing] pairs: (method A, method B) timed interleaved after the run (bench.claim_inputs)
    min_sample_seconds: float | None = None  # [timing] min_sample_seconds (bench.timing.min_sample_seconds)
    # (method, scene path, light kind) of the pairs a group names but that do not fit: the method does not
    # shade the scene's kind of light (``Method.light_kinds``); left out as the cells a scene does not need
    left_out: list = field(default_factory=list)


def _is_int(value) -> bool:
    """An integer, not a bool (``True`` is an ``int`` in Python, not a seed)."""
    return isinstance(value, int) and not isinstance(value, bool)


def _check_name(source: str, key: str, name) -> None:
    """Matrix and group names follow the scene files' rule (length, no control characters)."""
    from methods.scene_file import name_problem

    if not isinstance(name, str):
        raise MatrixError(source, key, f"expected a string, got {name!r}")
    problem = name_problem(name)
    if problem:
        raise MatrixError(source, key, problem)


def resolve_scene(name: str, source: str, key: str) -> str:
    candidates = [REPO_ROOT / "scenes" / f"{name}.toml", REPO_ROOT / name, Path(name)]
    for c in candidates:
        if c.exists() and not c.is_file():
            from methods.scene_file import not_a_regular_file

            raise MatrixError(source, key, f"scene {name!r}: {c} {not_a_regular_file(c) or 'is not a regular file'}")
        if c.is_file():
            return str(c.resolve().relative_to(REPO_ROOT)) if c.resolve().is_relative_to(REPO_ROOT) else str(c.resolve())
    raise MatrixError(source, key, f"no scene {name!r} (looked for scenes/{name}.toml and the path itself)")


def load_matrix(path: str | Path) -> Matrix:
    from methods.interface import ParameterError
    from methods.registry import get_method

    path = Path(path)
    if not path.is_file() and (MATRICES / f"{path}.toml").is_file():
        path = MATRICES / f"{path}.toml"
    src = str(path)
    from methods.scene_file import not_a_regular_file

    if not_a_regular_file(path):
        raise MatrixError(src, "file", not_a_regular_file(path))
    too_large = limits.file_size_problem(path, limits.MAX_MATRIX_BYTES)
    if too_large:
        raise MatrixError(src, "file", f"{too_large}: not a matrix file")
    try:
        raw = path.read_bytes()
        data = limits.loads_toml(raw.decode("utf-8"), src)
    except OSError as exc:
        raise MatrixError(src, "file", f"cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise MatrixError(src, "file", f"not valid UTF-8 (byte 0x{raw[exc.start]:02x} at offset {exc.start})") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise MatrixError(src, "file", f"not valid TOML ({exc})") from exc
    except limits.NestingError:
        raise MatrixError(src, "file", f"nested deeper than {limits.MAX_NESTING} levels (the limit on nesting)") \
            from None
    allowed = {"name", "description", "truth", "timing", "group"}
    for k in data:
        if k not in allowed:
            raise MatrixError(src, k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
    truth = data.get("truth", {})
    timing = data.get("timing", {})
    for key, table in (("truth", truth), ("timing", timing)):
        if not isinstance(table, dict):
            raise MatrixError(src, key, f"expected a table ([{key}]), got {table!r}")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise MatrixError(src, key, f"expected a string, got {data[key]!r}")
    _check_name(src, "name", data.get("name", path.stem))
    for k in truth:
        if k not in ("spp", "seed", "estimator"):
            raise MatrixError(src, f"truth.{k}", "unknown key (allowed: estimator, seed, spp)")
    from reference.truth import DEFAULT_ESTIMATOR, ESTIMATORS

    estimator = truth.get("estimator", DEFAULT_ESTIMATOR)
    if estimator not in ESTIMATORS:
        raise MatrixError(src, "truth.estimator", f"unknown estimator {estimator!r} (known: {', '.join(ESTIMATORS)})")
    for k in timing:
        if k not in ("repeats", "pairs", "min_sample_seconds"):
            raise MatrixError(src, f"timing.{k}", "unknown key (allowed: min_sample_seconds, pairs, repeats)")
    pairs = timing.get("pairs", [])
    if not isinstance(pairs, list) or not all(isinstance(p, list) and len(p) in (2, 3) and
                                              all(isinstance(x, str) for x in p) for p in pairs):
        raise MatrixError(src, "timing.pairs", f"expected a list of [method A, method B] or [method A, method B, "
                                               f"group] pairs, got {pairs!r}")
    for p in pairs:
        for name in p[:2]:
            try:
                get_method(name)
            except ParameterError as exc:
                raise MatrixError(src, "timing.pairs", str(exc)) from None
    from reference.truth import DEFAULT_REPLICATES

    replicates = DEFAULT_REPLICATES[estimator]
    spp = truth.get("spp", 256)
    if not _is_int(spp) or spp < 0 or (spp and spp % replicates):
        raise MatrixError(src, "truth.spp", f"must be 0 or a positive multiple of {replicates} (the {estimator} "
                                            f"estimator's replicates), got {spp!r}")
    seed = truth.get("seed", 0)
    if not _is_int(seed) or not 0 <= seed <= 2 ** 32 - 1:  # Mitsuba's seed is 32-bit: larger ones repeat
        raise MatrixError(src, "truth.seed", f"must be an integer in [0, 2^32 - 1], got {seed!r}")
    repeats = timing.get("repeats", 3)
    if not _is_int(repeats) or not 1 <= repeats <= MAX_REPEATS:
        raise MatrixError(src, "timing.repeats", f"must be an integer in [1, {MAX_REPEATS}], got {repeats!r}")
    min_sample = timing.get("min_sample_seconds")
    if min_sample is not None and (isinstance(min_sample, bool) or not isinstance(min_sample, (int, float))
                                   or not 0.0 < float(min_sample) <= 60.0):
        raise MatrixError(src, "timing.min_sample_seconds", f"must be seconds in (0, 60], got {min_sample!r}")
    groups = data.get("group")
    if not isinstance(groups, list) or not groups:
        raise MatrixError(src, "group", "expected at least one [[group]]")
    m = Matrix(str(data.get("name", path.stem)), src, spp, seed, repeats, description=str(data.get("description", "")),
               estimator=estimator, pairs=tuple(tuple(p) for p in pairs),
               min_sample_seconds=None if min_sample is None else float(min_sample))
    from methods.scene_file import light_kind_of

    seen, light_kinds, resolved = set(), {}, {}
    planned = 0  # cells asked for so far, duplicates included (each is checked before it runs)
    for gi, g in enumerate(groups):
        gk = f"group[{gi}]"
        if not isinstance(g, dict):
            raise MatrixError(src, gk, f"expected a table ([[group]]), got {g!r}")
        for k in g:
            if k not in ("name", "scenes", "image_sizes", "methods", "truth_spp"):
                raise MatrixError(src, f"{gk}.{k}", "unknown key (allowed: image_sizes, methods, name, scenes, "
                                                    "truth_spp)")
        if "name" in g:
            _check_name(src, f"{gk}.name", g["name"])
        g_spp = g.get("truth_spp")
        if g_spp is not None and (not _is_int(g_spp) or g_spp < 0 or (g_spp and g_spp % replicates)):
            raise MatrixError(src, f"{gk}.truth_spp", f"must be 0 or a positive multiple of {replicates} (the "
                                                      f"{estimator} estimator's replicates), got {g_spp!r}")
        scenes = g.get("scenes")
        if not isinstance(scenes, list) or not scenes or not all(isinstance(s, str) for s in scenes):
            raise MatrixError(src, f"{gk}.scenes", "expected a non-empty list of scene names or paths")
        sizes = g.get("image_sizes", [None])
        if not isinstance(sizes, list) or not sizes or not all(s is None or (_is_int(s) and 1 <= s <= MAX_SIZE)
                                                  for s in sizes):
            raise MatrixError(src, f"{gk}.image_sizes", f"expected a list of sizes in 1..{MAX_SIZE} (at most "
                                                        f"{limits.MAX_PIXELS} pixels), got {sizes!r}")
        methods = g.get("methods")
        if not isinstance(methods, dict) or not methods:
            raise MatrixError(src, f"{gk}.methods", "expected [group.methods.NAME] tables")
        for mname, sweep in methods.items():
            mk = f"{gk}.methods.{mname}"
            try:
                cls = get_method(mname)
            except ParameterError as exc:
                raise MatrixError(src, mk, str(exc)) from None
            if not isinstance(sweep, dict):
                raise MatrixError(src, mk, "expected a table of parameter = value or [values]")
            keys = sorted(sweep)
            lists = [sweep[k] if isinstance(sweep[k], list) else [sweep[k]] for k in keys]
            params = cls.param_map()
            for k, values in zip(keys, lists):
                if not values:
                    raise MatrixError(src, f"{mk}.{k}", "an empty sweep")
                typed = params[k].type if k in params else str
                for v in values:  # TOML values are typed: "16" is a string, not the number 16 ("1_6" was 16)
                    if typed is not str and isinstance(v, str):
                        raise MatrixError(src, f"{mk}.{k}", f"expected {typed.__name__}, got the string {v!r} "
                                                            f"(write it without quotes)")
            planned += math.prod(len(v) for v in lists) * len(scenes) * len(sizes)
            if planned > limits.MAX_MATRIX_CELLS:  # counted before the sweep is expanded
                raise MatrixError(src, mk, f"the matrix reaches {planned} cells here, more than the limit of "
                                           f"{limits.MAX_MATRIX_CELLS} per matrix")
            for combo in itertools.product(*lists):
                given = dict(zip(keys, combo))
                try:
                    b, r = cls.resolve_params(given)
                except ParameterError as exc:
                    raise MatrixError(src, mk, str(exc)) from None
                for s in scenes:
                    if (gk, s) not in resolved:  # once a scene of a group: a sweep of N settings reads it once
                        resolved[(gk, s)] = resolve_scene(s, src, f"{gk}.scenes")
                    scene_path = resolved[(gk, s)]
                    if scene_path not in light_kinds:
                        light_kinds[scene_path] = light_kind_of(REPO_ROOT / scene_path)
                    kind = light_kinds[scene_path]
                    if kind not in cls.light_kinds:
                        if (mname, scene_path, kind) not in m.left_out:
                            m.left_out.append((mname, scene_path, kind))
                        continue
                    for size in sizes:
                        cell = Cell(str(g.get("name", gk)), scene_path, size, mname, tuple(sorted(b.items())),
                                    tuple(sorted(r.items())), g_spp, tuple(sorted(given.items())))
                        ident = (cell.scene_path, cell.image_size, cell.method, cell.build_params, cell.render_params,
                                 cell.spp_or(spp))
                        if ident not in seen:  # a cell listed by two groups runs once
                            seen.add(ident)
                            m.cells.append(cell)
    # cells sharing a scene, size, method and build are adjacent: one build serves them
    m.cells.sort(key=lambda c: (c.scene_path, c.image_size or 0, c.spp_or(m.spp), c.method, repr(c.build_params),
                                repr(c.render_params)))
    return m
