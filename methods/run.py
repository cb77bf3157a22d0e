"""Running one method on one scene: G-buffer, build stages, render, images."""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field

import numpy as np

from .gbuffer import GBuffer, compute_gbuffer
from .interface import SHADING_PARAM_NAMES, Context, StageRecord, StageRecorder
from .raycast import RayCaster
from .interface import ParameterError
from .registry import get_method, light_problem
from .scene import Scene
from .occluders import any_possible_occluder
from .segments import Segments
from .shading import Shading, ShadingWork, shade_segments, specular_rule
from .work import Work, counting


@dataclass
class Prepared:
    """The per-scene work shared by every method (not charged to any)."""

    scene: Scene
    caster: RayCaster
    gbuffer: GBuffer
    seconds: dict = field(default_factory=dict)
    any_occluder: bool = True


def prepare(scene: Scene) -> Prepared:
    t0 = time.perf_counter()
    caster = RayCaster(scene.triangles)
    t1 = time.perf_counter()
    gbuffer = compute_gbuffer(scene, caster)
    t2 = time.perf_counter()
    seconds = {"ray caster": t1 - t0, "g-buffer": t2 - t1}
    if scene.light_kind != "line":  # polygon lights are shaded unshadowed (§2.2): no shadow work to skip
        return Prepared(scene, caster, gbuffer, seconds, True)
    occluder = any_possible_occluder(scene, gbuffer)
    seconds["occluder bound"] = time.perf_counter() - t2
    return Prepared(scene, caster, gbuffer, seconds, occluder)


@dataclass
class MethodResult:
    method: str
    params: dict
    scene: str
    scene_hash: str
    stages: list[StageRecord]
    images: dict[str, np.ndarray] | None  # None when the method did not apply
    reason: str | None = None  # why the method does not apply
    warnings: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    # the machine-independent counts of the build and render (methods.work); None when it did not apply
    work: Work | None = None
    shading_work: ShadingWork = field(default_factory=ShadingWork)  # the shared shading's own breakdown

    def summary(self) -> dict:
        return {
            "method": self.method, "params": self.params, "scene": self.scene, "scene_hash": self.scene_hash,
            "stages": [asdict(s) for s in self.stages], "reason": self.reason, "warnings": self.warnings,
            "info": self.info, "work": None if self.work is None else self.work.as_dict(),
            "shading_work": asdict(self.shading_work),
        }


def images_from(gb: GBuffer, shading: Shading) -> dict[str, np.ndarray]:
    return {
        "radiance": gb.image(shading.radiance.astype(np.float32)),
        "irradiance": gb.image(shading.irradiance.astype(np.float32)),
        "visibility": gb.image(shading.visibility.astype(np.float32)),
        "position": gb.image(gb.position.astype(np.float32)),
        "normal": gb.image(gb.normal.astype(np.float32)),
        "valid": gb.valid_mask(),
    }


def build_method(name: str, prepared: Prepared, params: dict | None = None):
    """Validate parameters and build. Returns ``(method, render_params,
    build_records, reason)``; ``method`` is None when the method does not
    apply (then ``reason`` says why)."""
    cls = get_method(name)
    build_params, render_params = cls.resolve_params(params)
    wrong_light = light_problem(cls, prepared.scene)
    if wrong_light:
        raise ParameterError(wrong_light)
    reason = cls.not_applicable(prepared.scene, {**build_params, **render_params})
    if reason:
        return None, render_params, [], reason
    recorder = StageRecorder()
    ctx = Context(prepared.scene, prepared.gbuffer, prepared.caster, recorder)
    if not prepared.any_occluder:
        # nothing can lie between a shaded point and the light: no build, no shadow work
        method = Unoccluded(cls, build_params)
        return method, render_params, [], None
    method = cls(**build_params)
    work = Work()
    with counting(work):  # everything the build does, inside its stages or not (methods.work)
        method.build(ctx)
    method.build_work = work
    return method, render_params, recorder.records, None


class Unoccluded:
    """Stands in for any method on a scene where the bound test finds no
    possible occluder: the rendering stage shades the whole light."""

    def __init__(self, cls, build_params: dict):
        self.cls = cls
        self.build_params = build_params
        self.render_params_used: dict = {}
        self.info = {"shadow_work": "skipped: no triangle can lie between a shaded point and the light"}
        self.warnings: list[str] = []
        self.extra_images: dict = {}
        self.build_work = Work()
        self.render_work = Work()

    def render(self, ctx: Context, **render_params) -> Shading:
        with ctx.stage(self.cls.render_stage):
            return shade_segments(ctx.scene, ctx.gbuffer, Segments.full(ctx.gbuffer.count))


def render_method(method, prepared: Prepared, render_params: dict) -> tuple[Shading, list[StageRecord]]:
    recorder = StageRecorder()
    ctx = Context(prepared.scene, prepared.gbuffer, prepared.caster, recorder)
    method.render_params_used = dict(render_params)
    # the shared shading parameters set the segment rule and never reach the method; a method that does not
    # shade segments (segment_shading = False) may name a parameter of its own alike (tanaka_takahashi's degree)
    segments = getattr(method, "segment_shading", True)  # Unoccluded stands in for a method and shades segments
    shared = SHADING_PARAM_NAMES if segments else ()
    own = {k: v for k, v in render_params.items() if k not in shared}
    rule = specular_rule(render_params.get("specular", "gauss_legendre"), render_params.get("chebyshev_degree", 16)) \
        if segments else nullcontext()
    work = Work()
    with counting(work), rule:  # everything the render does, the shared shading included (methods.work)
        shading = method.render(ctx, **own)
    method.render_work = work
    return shading, recorder.records


def run_method(name: str, prepared: Prepared, params: dict | None = None) -> MethodResult:
    """Build and render ``name`` on a prepared scene; unknown names and
    parameters raise ``ParameterError``."""
    method, render_params, build_records, reason = build_method(name, prepared, params)
    scene = prepared.scene
    if method is None:
        cls = get_method(name)
        b, r = cls.resolve_params(params)
        return MethodResult(name, {**b, **r}, scene.name, scene.content_hash(), [], None, reason=reason)
    shading, render_records = render_method(method, prepared, render_params)
    return result_from(name, method, prepared, shading, build_records + render_records)


def result_from(name: str, method, prepared: Prepared, shading: Shading, records: list[StageRecord]) -> MethodResult:
    images = images_from(prepared.gbuffer, shading)
    for key, values in method.extra_images.items():
        images[key] = prepared.gbuffer.image(values)
    scene = prepared.scene
    return MethodResult(name, {**method.build_params, **method.render_params_used}, scene.name,
                        scene.content_hash(), records, images, warnings=list(method.warnings),
                        info=dict(method.info), work=method.build_work.plus(method.render_work),
                        shading_work=shading.work)
