"""The truth cache: concurrent writers keep every manifest entry, a bad
entry is rendered again, an unwritable cache keeps the truth in memory, a
camera that sees nothing is refused before any truth is rendered."""

import json
import multiprocessing

from cli.main import main
from conftest import REPO


def _truth_worker(args):
    cache, scene_file, seed = args
    import os

    os.environ["PENUMBRA_CACHE"] = cache
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    scene = load_scene(scene_file).with_resolution(8, 8)
    return get_truth(scene, 32, seed=seed)[1]


def test_parallel_truth_renders_keep_every_manifest_entry(tmp_path):
    cache = tmp_path / "cache"
    jobs = [(str(cache), str(REPO / "scenes" / "fig15.toml"), seed) for seed in range(6)] * 2
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        keys = pool.map(_truth_worker, jobs)
    manifest = json.loads((cache / "manifest.json").read_text())
    assert set(manifest) == set(keys) and len(manifest) == 6
    assert len(list(cache.glob("*.npz"))) == 6


def test_truth_cache_entry_that_is_not_an_object_is_rerendered(tmp_path, monkeypatch, capsys):
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    scene = load_scene(REPO / "scenes" / "fig15.toml").with_resolution(8, 8)
    truth, key, path, cached = get_truth(scene, 32)
    path.with_suffix(".json").write_text('"a string"')
    _, _, _, cached = get_truth(scene, 32)
    assert not cached and "not an object" in capsys.readouterr().err
    assert get_truth(scene, 32)[3]  # and stored again


def test_unwritable_truth_cache_keeps_the_truth_in_memory(tmp_path, monkeypatch, capsys):
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("PENUMBRA_CACHE", str(blocker / "cache"))  # a folder under a file cannot be made
    scene = load_scene(REPO / "scenes" / "fig15.toml").with_resolution(8, 8)
    truth, _, _, cached = get_truth(scene, 32)
    assert not cached and truth.valid.any()
    assert "kept in memory only" in capsys.readouterr().err
    assert main(["reference", str(REPO / "scenes" / "fig15.toml"), "--spp", "32"]) == 0


def test_a_camera_that_sees_nothing_is_refused_before_the_truth(tmp_path, monkeypatch, capsys):
    text = (REPO / "scenes" / "fig15.toml").read_text()
    assert "target = [0.0, 0.0, 0.0]" in text
    scene = tmp_path / "away.toml"
    scene.write_text(text.replace("target = [0.0, 0.0, 0.0]", "target = [0.0, -8.0, 6.0]"))  # looks away
    cache = tmp_path / "cache"
    monkeypatch.setenv("PENUMBRA_CACHE", str(cache))
    assert main(["reference", str(scene), "--spp", "32"]) == 2
    err = capsys.readouterr().err
    assert "camera" in err and "sees no surface" in err and str(scene) in err
    assert not list(cache.glob("*.npz")) and not list(cache.glob("*.json"))  # no orphan entry
