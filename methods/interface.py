"""The method interface: every shadow method is a ``Method`` subclass with
named parameters (build or render), named build stages that are timed and
sized apart, and a render that returns the shared ``Shading``.

A sweep over a *render* parameter reuses one build (ann-benchmarks'
``fit`` / ``set_query_arguments`` split); a *build* parameter rebuilds.
"""

from __future__ import annotations

import re
import time
from abc import ABC, abstractmethod
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from . import jit
from .gbuffer import GBuffer
from .kernels import segment_shading
from .raycast import RayCaster
from .scene import Scene
from .shading import Shading
from .work import Work, count, counting


# The largest ``chunk_pairs`` of the clipping methods (exact, light_buffer, polygonal_shadow_map): pairs
# clipped per vectorized block, 16x exact's default. A block takes ~40 B per pair (measured: peak RSS of exact
# on scenes/large/sphere20k.toml at 2^20 and 2^23 pairs), so under 1 GB; the parameter has no effect on the
# result, only on memory, and a larger one only risks running out of it.
MAX_CHUNK_PAIRS = 1 << 24


class ParameterError(ValueError):
    """An unknown method, an unknown parameter, or a value out of range."""


# The text forms a number given as a string (``--set KEY=VALUE``) may take.
_NUMBER_TEXT = {
    int: re.compile(r"[+-]?[0-9]+"),
    float: re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?(inf|infinity|nan)", re.IGNORECASE),
}


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    kind: str  # "build" | "render"
    doc: str
    type: type = float
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple | None = None

    def coerce(self, value: Any, method: str) -> Any:
        """Validate (and, from CLI strings, convert) a value."""
        where = f"method {method!r}, parameter {self.name!r}"
        if isinstance(value, str) and self.type is not str:
            text = value
            try:
                # only plain ASCII forms: Python's int() and float() would also read "1_6" as 16, " 16 ",
                # and digits of other scripts
                if self.type is not bool and not _NUMBER_TEXT[self.type].fullmatch(text):
                    raise ValueError(text)
                value = {"true": True, "false": False}[value.lower()] if self.type is bool else self.type(value)
            except (ValueError, KeyError):
                hint = {int: " (an optional sign and digits only: no underscores or spaces)",
                        float: " (sign, digits, point and exponent only: no underscores or spaces)"}
                raise ParameterError(f"{where}: cannot read {text!r} as {self.type.__name__}"
                                     + hint.get(self.type, "")) from None
        if self.type is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if self.type is int and isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, self.type) or (self.type is not bool and isinstance(value, bool)):
            raise ParameterError(f"{where}: expected {self.type.__name__}, got {value!r}")
        if self.type is float and not np.isfinite(value):
            raise ParameterError(f"{where}: not a finite number ({value!r})")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"{where}: {value!r} is not one of {list(self.choices)}")
        if self.minimum is not None and value < self.minimum:
            raise ParameterError(f"{where}: must be >= {self.minimum}, got {value!r}")
        if self.maximum is not None and value > self.maximum:
            raise ParameterError(f"{where}: must be <= {self.maximum}, got {value!r}")
        return value


# The shading parameters every method that shades visible segments (``Method.segment_shading``) accepts,
# defined once here: the rule of the Phong lobe's integral (``methods.shading.specular_rule``). They enter
# a method's resolved render parameters only when given, so that nothing recorded changes with the default;
# ``methods.run.render_method`` sets the rule around the render and the method never sees them.
SHADING_PARAMS = (
    Param("specular", "gauss_legendre", "render", "the Phong lobe's integral over a visible segment: "
          "'gauss_legendre' (graded panels) or 'chebyshev' (Poulin & Amanatides: one Chebyshev interpolant "
          "integrated exactly)", str, choices=segment_shading.SPECULAR_RULES),
    Param("chebyshev_degree", 16, "render", "the degree of the Chebyshev interpolant (with specular = "
          "'chebyshev' only; degree + 1 integrand evaluations a segment)", int,
          minimum=segment_shading.CHEBYSHEV_DEGREES[0], maximum=segment_shading.CHEBYSHEV_DEGREES[1]),
)
SHADING_PARAM_NAMES = tuple(p.name for p in SHADING_PARAMS)


@dataclass
class StageRecord:
    name: str
    seconds: float = 0.0
    bytes: int = 0  # bytes of the data structures this stage keeps
    detail: dict = field(default_factory=dict)  # e.g. the report's 40-byte model beside our layout
    work: Work = field(default_factory=Work)  # the work counts of this stage alone (methods.work)
    # Dr.Jit's compilation inside this stage, measured only under methods.jit.tracking (the cold run)
    jit: dict = field(default_factory=dict)


class StageRecorder:
    def __init__(self):
        self.records: list[StageRecord] = []

    @contextmanager
    def stage(self, name: str):
        record = StageRecord(name)
        tracked = jit.active()
        if tracked:
            jit.drain()  # kernels before this stage are not its own
        start = time.perf_counter()
        try:
            with counting(record.work):
                yield record
        finally:
            record.seconds = time.perf_counter() - start
            if tracked:
                record.jit = jit.drain()
            self.records.append(record)


@dataclass
class Context:
    """What every method may use: the scene, the shared G-buffer (the points
    to shade) and the scene's Mitsuba ray caster."""

    scene: Scene
    gbuffer: GBuffer
    caster: RayCaster
    recorder: StageRecorder

    def stage(self, name: str):
        return self.recorder.stage(name)

    def count(self, **counts) -> None:
        """The hook for work counts of a method's own algorithm (``methods.work``):
        e.g. ``ctx.count(pair_tests=n, crossings=m)``. Rays cast through
        ``ctx.caster``, texels of the shared map renderers, exact clipping's
        pair tests and the shared shading's evaluations are counted where
        they happen: a method counts only what no shared code does for it.
        ``ctx.count(rays=None)`` says a count cannot be given (not 0)."""
        count(**counts)


class Method(ABC):
    name: ClassVar[str]
    title: ClassVar[str]
    citation: ClassVar[str]
    params: ClassVar[tuple[Param, ...]] = ()
    build_stages: ClassVar[tuple[str, ...]] = ()  # in Table 1 order; rendering is always last
    render_stage: ClassVar[str] = "rendering"
    # the render stages in order: the rendering stage, then any stage timed apart (e.g. the shared shading)
    render_stages: ClassVar[tuple[str, ...]] = ("rendering",)
    analytic: ClassVar[bool] = False  # exact visible segments (to rounding), not an approximation
    # The parameter that trades time for accuracy (map resolution, light points, spp, ...), or None for a
    # method without one (exact clipping). Reports sort a method's settings by it, join its points in its
    # order on error-against-time plots and sweep it on convergence plots; it must name one of ``params``
    # (checked at registration) and be numeric.
    quality_param: ClassVar[str | None] = None
    # Whether the render shades visible segments by ``methods.shading.shade_segments``: then the method also
    # accepts ``SHADING_PARAMS`` (a method that shades point samples only sets it False and rejects them)
    segment_shading: ClassVar[bool] = True
    # The kinds of light the method shades (``methods.scene.LIGHT_KINDS``): a matrix leaves out the pairs of
    # a method and a scene whose light it does not shade, and a direct run refuses them
    light_kinds: ClassVar[tuple[str, ...]] = ("line",)
    # The light kinds for which this method is the analytic reference every error is also taken against
    # (``methods.registry.reference_method``): exact clipping for line lights
    reference_for: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **build_params):
        self.build_params = build_params
        self.render_params_used: dict[str, Any] = {}
        self.info: dict[str, Any] = {}  # counts worth reporting (fallbacks, holes, ...)
        self.warnings: list[str] = []  # caveats of a result that was still rendered
        self.extra_images: dict[str, np.ndarray] = {}  # per-point arrays saved beside the outputs
        # the work counts of the last build and render (methods.work), set by methods.run
        self.build_work = Work()
        self.render_work = Work()

    @classmethod
    def not_applicable(cls, scene: Scene, params: dict) -> str | None:
        """A reason when the method cannot produce a meaningful image of the
        scene at all; then it is skipped, not run."""
        return None

    @classmethod
    def estimated_bytes(cls, scene: Scene, params: dict) -> int:
        """Estimated peak memory of this method's own data structures (maps,
        buffers) on ``scene`` with these validated parameters, beyond the
        shared per-pixel cost (``methods.limits.BYTES_PER_PIXEL``). Checked
        against the free memory before any work (``methods.limits``); a
        method whose memory grows with a parameter overrides it."""
        return 0

    def build(self, ctx: Context) -> None:
        """Build the data structures, one ``ctx.stage(name)`` per build stage."""

    @abstractmethod
    def render(self, ctx: Context, **render_params) -> Shading:
        """Shade every G-buffer point, inside ``ctx.stage(self.render_stage)``."""

    @classmethod
    def param_map(cls) -> dict[str, Param]:
        return {p.name: p for p in cls.params}

    @classmethod
    def resolve_params(cls, given: dict | None) -> tuple[dict, dict]:
        """Defaults filled in and validated; split into (build, render)."""
        given = dict(given or {})
        known = cls.param_map()
        shared = {p.name: p for p in SHADING_PARAMS} if cls.segment_shading else {}
        unknown = sorted(set(given) - set(known) - set(shared))
        if unknown:
            raise ParameterError(f"method {cls.name!r}: unknown parameter(s) {unknown} "
                                 f"(known: {sorted(known | shared) or 'none'})")
        build, render = {}, {}
        for name, p in shared.items():  # only when given: the default records nothing
            if name in given:
                render[name] = p.coerce(given.pop(name), cls.name)
        rule = render.get("specular", "gauss_legendre")
        if "chebyshev_degree" in render and rule != "chebyshev":
            raise ParameterError(f"method {cls.name!r}, parameter 'chebyshev_degree': applies only with "
                                 f"specular = 'chebyshev' (got specular = {rule!r})")
        for p in cls.params:
            value = p.coerce(given[p.name], cls.name) if p.name in given else p.default
            (build if p.kind == "build" else render)[p.name] = value
        return build, render
