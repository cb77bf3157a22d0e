"""The command line: files written, exit codes, messages."""

import fcntl
import json
import subprocess
import sys

import numpy as np

from cli.main import main
from conftest import SCENES, REPO


def test_render_writes_result(tmp_path, capsys):
    out = tmp_path / "fig15"
    assert main(["render", str(SCENES / "fig15.toml"), "--method", "exact", "--out", str(out)]) == 0
    data = np.load(out / "result.npz")
    h, w = 256, 256
    assert data["radiance"].shape == (h, w, 3) and data["irradiance"].shape == (h, w, 3)
    assert data["visibility"].shape == (h, w) and data["valid"].dtype == bool
    assert data["position"].shape == (h, w, 3) and data["normal"].shape == (h, w, 3)
    v = data["visibility"][data["valid"]]
    assert v.min() >= 0.0 and v.max() <= 1.0 and (v < 1).any()
    meta = json.loads((out / "result.json").read_text())
    assert meta["method"] == "exact" and meta["scene"] == "fig15" and len(meta["scene_hash"]) == 64
    assert [s["name"] for s in meta["stages"]] == ["rendering", "shading"] and meta["stages"][0]["seconds"] > 0
    assert meta["provenance"]["versions"]["mitsuba"] == "3.9.1"
    assert (out / "radiance.png").stat().st_size > 1000
    _assert_exr_holds(out / "radiance.exr", data["radiance"])
    assert not list(out.glob(".*.tmp"))


def _assert_exr_holds(path, radiance):
    """radiance.exr, read back by Mitsuba, is the stored linear radiance to float32 precision (bit for bit:
    EXR stores float32 and no tone map or colour conversion is applied)."""
    from methods.mitsuba_backend import mitsuba

    mi = mitsuba()
    bitmap = mi.Bitmap(str(path))
    assert bitmap.pixel_format() == mi.Bitmap.PixelFormat.RGB and bitmap.component_format() == mi.Struct.Type.Float32
    assert not bitmap.srgb_gamma()  # linear
    np.testing.assert_array_equal(np.array(bitmap), np.asarray(radiance, dtype=np.float32))


def test_render_scenes_resumes(tmp_path, capsys):
    scene = tmp_path / "s"
    scene.mkdir()
    (scene / "a.toml").write_text((SCENES / "fig15.toml").read_text().replace("[256, 256]", "[32, 32]"))
    out = tmp_path / "out"
    assert main(["render-scenes", str(scene), "--out", str(out)]) == 0
    first = (out / "fig15" / "result.json").stat().st_mtime_ns
    assert main(["render-scenes", str(scene), "--out", str(out)]) == 0
    assert (out / "fig15" / "result.json").stat().st_mtime_ns == first  # skipped, not redone
    (out / "fig15" / "radiance.exr").unlink()  # a result written before radiance.exr existed: redone
    assert main(["render-scenes", str(scene), "--out", str(out)]) == 0
    assert (out / "fig15" / "radiance.exr").is_file()
    first = (out / "fig15" / "result.json").stat().st_mtime_ns
    assert main(["render-scenes", str(scene), "--out", str(out), "--force"]) == 0
    assert (out / "fig15" / "result.json").stat().st_mtime_ns != first


def test_errors_exit_nonzero_with_message(tmp_path, capsys):
    assert main(["render", str(SCENES / "fig15.toml"), "--method", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err
    assert main(["render", str(SCENES / "fig15.toml"), "--method", "exact", "--set", "bogus=1",
                 "--out", str(tmp_path)]) == 2
    assert "unknown parameter(s) ['bogus']" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENES / "fig15.toml").read_text().replace("fov = 40.0", "fov = nan"))
    assert main(["render", str(bad), "--method", "exact", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: camera.fov: not a finite number" in err
    assert not (tmp_path / "o").exists()


def test_the_console_script_names_the_cli():
    """pyproject.toml's ``penumbra`` entry point is ``cli.main:main`` (an
    installed script made before the CLI moved needs ``pip install -e .``)."""
    import importlib
    import tomllib

    import cli.main

    entry = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]["penumbra"]
    module, _, name = entry.partition(":")
    assert getattr(importlib.import_module(module), name) is cli.main.main


def test_console_script_help():
    exe = REPO / ".venv" / "bin" / "penumbra"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cli.main"]
    res = subprocess.run(cmd + ["--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "render-scenes" in res.stdout
    res = subprocess.run(cmd + ["render", "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "result.npz" in res.stdout
    res = subprocess.run(cmd + ["render"], capture_output=True, text=True)
    assert res.returncode != 0


def test_a_reader_that_stops_early_is_no_error():
    """`penumbra methods | head -1`: the pipe closes under the listing; the command ends quietly with 0."""
    exe = REPO / ".venv" / "bin" / "penumbra"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cli.main"]
    proc = subprocess.Popen(cmd + ["methods"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # a one-page pipe (Linux's F_SETPIPE_SZ; set while the command still imports): the listing (~16 kB) cannot
    # all be written before the reader goes, so the command certainly writes into a closed pipe
    fcntl.fcntl(proc.stdout.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 4096)
    assert proc.stdout.readline().startswith("exact:")
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 0 and "Broken pipe" not in err and "Traceback" not in err


def test_reference_defaults_are_the_paper_matrixs_truth(tmp_path, monkeypatch):
    """Without --spp and --estimator, ``reference`` takes paper.toml's
    [truth] (read here with tomllib, apart from the matrix loader it uses)."""
    import tomllib

    import reference.cache

    paper = tomllib.loads((REPO / "bench" / "matrices" / "paper.toml").read_text())["truth"]
    asked = {}

    def get_truth(scene, spp, seed, **kw):
        asked.update(spp=spp, estimator=kw["estimator"])
        raise KeyboardInterrupt  # stop before any render: main answers 130

    monkeypatch.setattr(reference.cache, "get_truth", get_truth)
    assert main(["reference", str(SCENES / "fig15.toml")]) == 130
    assert asked == {"spp": paper["spp"], "estimator": paper["estimator"]}
    assert main(["reference", str(SCENES / "fig15.toml"), "--spp", "64", "--estimator", "independent"]) == 130
    assert asked == {"spp": 64, "estimator": "independent"}


def test_reference_command_writes_truth_with_variance(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    scene = tmp_path / "s.toml"
    scene.write_text((SCENES / "fig15.toml").read_text().replace("[256, 256]", "[24, 24]"))
    out = tmp_path / "truth"
    assert main(["reference", str(scene), "--spp", "64", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "rendered in" in said and "noise floor" in said
    data = np.load(out / "result.npz")
    for k in ("radiance", "irradiance", "visibility"):
        assert data[k].shape[:2] == (24, 24) and data[f"{k}_var"].shape == data[k].shape
        assert np.all(data[f"{k}_var"] >= 0)
    _assert_exr_holds(out / "radiance.exr", data["radiance"])
    meta = json.loads((out / "result.json").read_text())
    assert meta["settings"]["spp"] == 64 and meta["settings"]["sampler"] == "independent"
    # written by the one result writer (bench.output.write_result_files), as render's result.json
    assert meta["method"] == "truth" and meta["exposure"] > 0 and meta["provenance"]["versions"]["mitsuba"] == "3.9.1"
    assert main(["reference", str(scene), "--spp", "64"]) == 0
    assert "(cache)" in capsys.readouterr().out
    assert main(["reference", str(scene), "--spp", "50"]) == 2  # not a multiple of the 16 replicates


def test_bench_commands_reject_bad_input(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a result folder" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: file: cannot read" in capsys.readouterr().err
    (tmp_path / "res").mkdir()
    assert main(["check", str(tmp_path / "res"), "--baseline", str(tmp_path / "nope.json")]) == 2
    assert main(["stability", "--methods", "warp", "--out", str(tmp_path / "st")]) == 2
    assert "unknown method 'warp'" in capsys.readouterr().err
