"""Running one method on one scene: G-buffer, build stages, render, images."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .gbuffer import GBuffer, compute_gbuffer
from .interface import Context, StageRecord, StageRecorder
from .raycast import RayCaster
from .registry import get_method
from .scene import Scene
from .shading import Shading, ShadingWork


@dataclass
class Prepared:
    """The per-scene work shared by every method (not charged to any)."""

    scene: Scene
    caster: RayCaster
    gbuffer: GBuffer
    seconds: dict = field(default_factory=dict)


def prepare(scene: Scene) -> Prepared:
    t0 = time.perf_counter()
    caster = RayCaster(scene.triangles)
    t1 = time.perf_counter()
    gbuffer = compute_gbuffer(scene, caster)
    t2 = time.perf_counter()
    return Prepared(scene, caster, gbuffer, {"ray caster": t1 - t0, "g-buffer": t2 - t1})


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
    work: ShadingWork = field(default_factory=ShadingWork)

    def summary(self) -> dict:
        return {
            "method": self.method, "params": self.params, "scene": self.scene, "scene_hash": self.scene_hash,
            "stages": [asdict(s) for s in self.stages], "reason": self.reason, "warnings": self.warnings,
            "info": self.info, "work": asdict(self.work),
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


def run_method(name: str, prepared: Prepared, params: dict | None = None) -> MethodResult:
    """Build and render ``name`` on a prepared scene; unknown names and
    parameters raise ``ParameterError``."""
    cls = get_method(name)
    build_params, render_params = cls.resolve_params(params)
    all_params = {**build_params, **render_params}
    scene = prepared.scene
    reason = cls.not_applicable(scene, all_params)
    if reason:
        return MethodResult(name, all_params, scene.name, scene.content_hash(), [], None, reason=reason)
    recorder = StageRecorder()
    ctx = Context(scene, prepared.gbuffer, prepared.caster, recorder)
    method = cls(**build_params)
    method.build(ctx)
    shading = method.render(ctx, **render_params)
    images = images_from(prepared.gbuffer, shading)
    for key, values in method.extra_images.items():
        images[key] = prepared.gbuffer.image(values)
    return MethodResult(name, all_params, scene.name, scene.content_hash(), recorder.records,
                        images, warnings=list(method.warnings),
                        info=dict(method.info), work=shading.work)
