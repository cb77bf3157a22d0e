"""The bounds of a matrix run, checked before any work (``methods.limits``
holds the bounds themselves; README, "Limits")."""

from __future__ import annotations

from pathlib import Path

from methods import limits
from infra.paths import REPO_ROOT

from .matrix import Matrix


def check_run(matrix: Matrix, workers: int | None, scheduler: str | None) -> None:
    """Refuse, before any work, a run whose ``--workers`` exceed the cores'
    bound, or whose largest render (pixels and the method's own maps,
    ``methods.limits.render_bytes``) does not fit in the free memory: in
    this process, or ``--workers`` of them at once (the largest that many
    together). With ``--scheduler`` the memory is the workers', not ours:
    only the hard bounds apply."""
    from methods.scene_file import load_scene

    limits.check_workers(workers)
    if scheduler:
        return
    scenes: dict[tuple[str, int | None], object] = {}
    estimates = []
    for c in matrix.cells:
        key = (c.scene_path, c.image_size)
        if key not in scenes:
            path = REPO_ROOT / c.scene_path if not Path(c.scene_path).is_absolute() else Path(c.scene_path)
            scene = load_scene(path)
            scenes[key] = scene.with_resolution(c.image_size, c.image_size) if c.image_size else scene
        scene = scenes[key]
        px, own = limits.render_bytes(scene, c.method, c.params)
        estimates.append((px + own, c, scene))
    if not estimates:
        return
    estimates.sort(key=lambda e: -e[0])
    concurrent = min(workers or 1, len(estimates))
    need = sum(e[0] for e in estimates[:concurrent])
    free = limits.free_memory()
    if need > free[0]:
        est, cell, scene = estimates[0]
        at_once = f"; {concurrent} workers at once, the largest cells together: {limits.gib(need)}" \
            if concurrent > 1 else ""
        raise limits.LimitError(f"{matrix.source}: group {cell.group!r}: scene {Path(cell.scene_path).stem}, "
                                f"{limits.memory_text(scene, cell.method, dict(cell.given))}{at_once}, more than "
                                f"the {limits.gib(free[0])} free ({free[1]})")
