"""What a map method's timed stages hold (the time axis compares algorithms): fitting the maps' frame to
the shaded points is part of a build's work and falls inside one of its timed stages, for every map
method; the cell size reported as ``info["texel_size"]`` is a diagnostic and falls outside them. Each is
checked on a virtual clock: the stages read it (``methods.interface``'s ``time``), and only the function
under test advances it, by ``DELAY``; so a build's stage seconds are DELAY per call inside a stage and
exactly 0 outside, whatever the machine's load."""

import sys
from types import SimpleNamespace

import pytest

from methods import interface, shadow_maps
from methods.run import build_method, prepare
from methods.scene_file import load_scene
from conftest import SCENES

DELAY = 1000.0  # virtual seconds a call of the function under test adds to the stages' clock

MAP_METHODS = {  # id -> (method, build parameters)
    "pcf": ("pcf", {"resolution": 32}),
    "pcss": ("pcss", {"resolution": 32}),
    "point_shadow_maps": ("point_shadow_maps", {"points": 2, "resolution": 32}),
    "view_interpolation": ("view_interpolation", {"views": 1, "resolution": 32}),
    "multilayer_view_interpolation": ("multilayer_view_interpolation", {"views": 1, "resolution": 32}),
    "polygonal_shadow_map": ("polygonal_shadow_map", {"resolution": 32}),
    # no map stage: the frame is fitted in the critical points' stage
    "polygonal_shadow_map-scanline": ("polygonal_shadow_map", {"resolution": 32, "critical_points": "scanline"}),
}


@pytest.fixture(scope="module")
def prepared():
    return prepare(load_scene(SCENES / "fig15.toml").with_resolution(24, 24))


def _slowed(monkeypatch, name):
    """The stages' clock made virtual, and every binding of ``methods.shadow_maps.<name>`` (the module's
    and each importer's) advancing it by DELAY a call: nothing else moves it."""
    real = getattr(shadow_maps, name)
    clock = SimpleNamespace(now=0.0)
    monkeypatch.setattr(interface, "time", SimpleNamespace(perf_counter=lambda: clock.now))

    def slow(*args, **kwargs):
        clock.now += DELAY
        return real(*args, **kwargs)

    for module in list(sys.modules.values()):
        if (getattr(module, "__name__", "") or "").startswith("methods") and getattr(module, name, None) is real:
            monkeypatch.setattr(module, name, slow)


def _build_seconds(prepared, method, params):
    obj, _, records, reason = build_method(method, prepared, dict(params))
    assert obj is not None, reason
    return sum(r.seconds for r in records), obj


@pytest.mark.parametrize("case", sorted(MAP_METHODS))
def test_fitting_the_frame_is_timed_and_the_texel_diagnostic_is_not(prepared, case, monkeypatch):
    method, params = MAP_METHODS[case]
    _build_seconds(prepared, method, params)  # compiled and warm
    with monkeypatch.context() as m:
        _slowed(m, "fit_frame")
        seconds, _ = _build_seconds(prepared, method, params)
        assert seconds == DELAY, f"{method}: fit_frame ran {seconds / DELAY:g} times inside the timed stages, not once"
    with monkeypatch.context() as m:
        _slowed(m, "receiver_texel")
        seconds, obj = _build_seconds(prepared, method, params)
        assert seconds == 0.0, f"{method}: the texel-size diagnostic ran inside a timed stage"
        assert obj.info["texel_size"] > 0
