import copy
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from methods.gbuffer import GBuffer
from infra.paths import REPO_ROOT as REPO
from methods.scene import Light, Material, Scene, Camera, SceneObject


# Hypothesis profiles, chosen by the environment variable HYPOTHESIS_PROFILE:
# - "deterministic" (the default, used by the README's command and CI): the
#   same 60 examples per test on every run and machine (derandomized, from
#   the test's own source), no example database, so a fresh clone and a
#   used one run exactly the same examples and a failure is reproducible
#   from the log alone (print_blob);
# - "explore" (opt-in, ``HYPOTHESIS_PROFILE=explore``): random, 1000
#   examples per test, with the default database under .hypothesis/ so
#   that failures it finds are replayed until fixed.
# Tests take every setting from the loaded profile (no per-test settings).
_COMMON = dict(deadline=None, print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("deterministic", derandomize=True, database=None, max_examples=60, **_COMMON)
settings.register_profile("explore", derandomize=False, max_examples=1000, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
SCENES = REPO / "scenes"

# Timed samples of 1 ms instead of 0.2 s (bench/timing.py): the tests check what a run stores and
# computes, never how fast it is (speed belongs in the benchmarks), and every matrix a test runs would
# otherwise spend >= 2 x repeats x 0.2 s a cell looping renders. Subprocesses inherit it.
os.environ.setdefault("PENUMBRA_MIN_SAMPLE_SECONDS", "0.001")

BASE_SCENE = {
    "camera": {"eye": [0.0, -4.0, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov": 40.0,
               "resolution": [64, 64]},
    "light": {"end0": [-1.0, 0.0, 2.0], "end1": [1.0, 0.0, 2.0], "intensity": [1.0, 1.0, 1.0]},
    "materials": {"floor": {"kd": [0.6, 0.6, 0.6]}},
    "objects": [{"type": "quad", "points": [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], "material": "floor"}],
}


@pytest.fixture
def base_scene_dict():
    return copy.deepcopy(BASE_SCENE)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def point_scene(light: Light, materials=None) -> Scene:
    """A scene holding only a light and materials, for shading unit tests."""
    materials = materials or (Material("m", np.full(3, 0.5), np.zeros(3), 1.0),)
    cam = Camera(np.array([0.0, -5.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]), 40.0, 1, 1)
    tri = np.array([[[0.0, 0.0, -50.0], [1.0, 0.0, -50.0], [0.0, 1.0, -50.0]]])
    return Scene("unit", "<test>", cam, light, tuple(materials), tri, np.zeros(1, dtype=np.int32),
                 (SceneObject("t", "triangle", False, 0, 1),))


def points_gbuffer(x, normal, view=None, material=None) -> GBuffer:
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    n = np.atleast_2d(np.asarray(normal, dtype=np.float64))
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    n = np.broadcast_to(n, x.shape).copy()
    view = n.copy() if view is None else np.broadcast_to(np.atleast_2d(view), x.shape).copy()
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    p = len(x)
    material = np.zeros(p, dtype=np.int32) if material is None else np.asarray(material, dtype=np.int32)
    return GBuffer(p, 1, np.arange(p), x, n, view, np.zeros(p, dtype=np.int64), material)


def add_decoy(d: dict) -> dict:
    """A small triangle above the light: it can shade nothing (the light is
    between it and everything below), but the scene-level bound test sees a
    possible occluder, so the methods do their full shadow work."""
    top = max(d["light"]["end0"][2], d["light"]["end1"][2]) + 1.0
    d["objects"].append({"type": "triangle", "points": [[5.0, 5.0, top], [5.5, 5.0, top], [5.0, 5.5, top]],
                         "material": list(d["materials"])[0], "name": "decoy"})
    return d


def one_error_line(capsys, *words):
    """The captured output is one line ``penumbra: error: ...`` holding every word (no traceback)."""
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("penumbra: error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]
