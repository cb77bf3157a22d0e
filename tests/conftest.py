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

# Under pytest-xdist (the README's ``-n auto``, with ``--dist loadgroup`` from pyproject.toml) a fixture is
# built once per worker that asks for it. So every test that uses a session fixture running a whole matrix
# goes to one worker (the matrix runs once per session, not once per worker), and the other tests go with
# their module (a module's own fixtures, e.g. test_stability's run of the stability suite, are built once).
SHARED_STORES = ("smoke_store",)


def pytest_collection_modifyitems(config, items):
    for item in items:
        shared = [name for name in SHARED_STORES if name in getattr(item, "fixturenames", ())]
        item.add_marker(pytest.mark.xdist_group(shared[0] if shared else item.nodeid.split("::")[0]))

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


# --- the small store ----------------------------------------------------------------------------------------
# One matrix for the tests of the store, the runner, the metrics and the limits: fig15 at 16x16, exact and
# point_sampling(points = 2, 4), three cells. It is run once per session and per truth setting (a truth-free
# variant, ``spp = 0``, and one with a 64-spp truth for the truth metrics); each test gets a copy of the
# finished store in its own tmp_path and never writes the one built. Copying three cells' files takes
# milliseconds where a run takes a second and more on this machine.

SMALL = """
name = "small"
[truth]
spp = 0
[timing]
repeats = 1
[[group]]
scenes = ["fig15"]
image_sizes = [16]
[group.methods.exact]
[group.methods.point_sampling]
points = [2, 4]
"""
SMALL_CELLS = 3
TRUTH_SPP = 64  # the truth of ``small_with_truth``: enough for its metrics to be defined, cheap at 16x16


def small_matrix_text(truth_spp: int = 0) -> str:
    """The small matrix, with a truth of ``truth_spp`` samples per pixel (0: none)."""
    assert "\nspp = 0\n" in SMALL
    return SMALL.replace("\nspp = 0\n", f"\nspp = {truth_spp}\n")


@pytest.fixture(scope="session")
def _built_small_stores(tmp_path_factory):
    """truth_spp -> a folder holding small.toml, res/ (the finished store) and cache/ (its truth cache),
    run the first time a test asks for it. Read only: tests get copies (``_copy_small``)."""
    from bench.matrix import load_matrix
    from bench.runner import run_matrix

    built = {}

    def get(truth_spp):
        if truth_spp not in built:
            root = tmp_path_factory.mktemp(f"small-store-spp{truth_spp}")
            (root / "small.toml").write_text(small_matrix_text(truth_spp))
            with pytest.MonkeyPatch.context() as mp:
                mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
                run_matrix(load_matrix(root / "small.toml"), root / "res")
            built[truth_spp] = root
        return built[truth_spp]

    return get


def _small_matrix(tmp_path, monkeypatch, truth_spp):
    from bench.matrix import load_matrix

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "small.toml"
    path.write_text(small_matrix_text(truth_spp))
    return load_matrix(path)


def _copy_small(built, tmp_path):
    """The finished store as ``tmp_path/res`` and its truth cache as ``tmp_path/cache`` (the test's
    PENUMBRA_CACHE), so a rerun finds the truth it was scored against."""
    import shutil

    shutil.copytree(built / "res", tmp_path / "res")
    if (built / "cache").is_dir():
        shutil.copytree(built / "cache", tmp_path / "cache", dirs_exist_ok=True)
    return tmp_path / "res"


@pytest.fixture
def small(tmp_path, monkeypatch):
    """The small matrix (no truth) as ``tmp_path/small.toml``, loaded; PENUMBRA_CACHE under tmp_path."""
    return _small_matrix(tmp_path, monkeypatch, 0)


@pytest.fixture
def small_store(small, _built_small_stores, tmp_path):
    """``tmp_path/res``: a copy of the small matrix's finished store (``small`` is its matrix)."""
    return _copy_small(_built_small_stores(0), tmp_path)


@pytest.fixture
def small_with_truth(tmp_path, monkeypatch):
    """The small matrix with a TRUTH_SPP truth, as ``tmp_path/small.toml``, loaded."""
    return _small_matrix(tmp_path, monkeypatch, TRUTH_SPP)


@pytest.fixture
def small_with_truth_store(small_with_truth, _built_small_stores, tmp_path):
    """``tmp_path/res``: a copy of the finished store of ``small_with_truth``, its truth cache beside it."""
    return _copy_small(_built_small_stores(TRUTH_SPP), tmp_path)


# --- the smoke store ----------------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def smoke_store(tmp_path_factory):
    """The smoke matrix (every method, bench/matrices/smoke.toml) run once in-process, with a truth cache of
    its own: the claims' smoke report and the Dask runs' reference scores read it. Read only (a report goes
    to a folder of the test's own)."""
    from bench.matrix import load_matrix
    from bench.runner import run_matrix

    root = tmp_path_factory.mktemp("smoke")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
        run_matrix(load_matrix("smoke"), root / "store")
    return root / "store"


# --- reports without drawing --------------------------------------------------------------------------------
@pytest.fixture
def figures_not_drawn(monkeypatch):
    """matplotlib's drawing skipped: ``Figure.savefig`` writes a 1 x 1 PNG under the name it was given and
    ``Figure.tight_layout`` does nothing; every plot call before them still runs on the report's data. For
    tests of what a report says (its text, tables, file names and error messages), not of its pictures:
    drawing is most of a small report's time (a 3-cell store's report: 6.2 s drawn, 1.3 s not, on the
    loaded 2-core machine). test_report.py, test_bench.py's stored-results report and test_claims.py's
    smoke report draw every figure."""
    import io

    import matplotlib.figure
    import matplotlib.image

    buf = io.BytesIO()
    matplotlib.image.imsave(buf, np.zeros((1, 1, 4)), format="png")
    png = buf.getvalue()

    def savefig(self, fname, *args, **kwargs):
        if hasattr(fname, "write"):
            fname.write(png)
        else:
            with open(fname, "wb") as f:
                f.write(png)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    monkeypatch.setattr(matplotlib.figure.Figure, "tight_layout", lambda self, *args, **kwargs: None)
