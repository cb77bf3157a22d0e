"""Registry and parameter validation."""

import pytest

from methods.interface import ParameterError
from methods.registry import available, get_method


def test_registry_scans_algorithms():
    methods = available()
    assert "exact" in methods
    for name, cls in methods.items():
        assert cls.name == name and cls.title and cls.citation
        assert cls.render_stage not in cls.build_stages


def test_unknown_method_lists_known():
    with pytest.raises(ParameterError, match=r"unknown method 'nope' \(available: .*exact"):
        get_method("nope")


def test_parameters_are_validated():
    exact = get_method("exact")
    build, render = exact.resolve_params({})
    assert render == {"chunk_pairs": 1 << 20} and build == {}
    assert exact.resolve_params({"chunk_pairs": "4096"})[1]["chunk_pairs"] == 4096
    with pytest.raises(ParameterError, match=r"method 'exact': unknown parameter\(s\) \['resolution'\]"):
        exact.resolve_params({"resolution": 100})
    with pytest.raises(ParameterError, match=r"parameter 'chunk_pairs': must be >= 1"):
        exact.resolve_params({"chunk_pairs": 0})
    with pytest.raises(ParameterError, match=r"cannot read 'many' as int"):
        exact.resolve_params({"chunk_pairs": "many"})


def test_each_method_declares_its_quality_parameter():
    """The report sorts, joins and sweeps a method's settings by its declared
    quality parameter (no per-method table in ``reports``): each is one of the
    method's numeric parameters, or None for exact clipping, whose result has
    no accuracy to trade."""
    from methods.registry import describe

    described = describe()
    for name, cls in available().items():
        q = cls.quality_param
        assert q is None or cls.param_map()[q].type in (int, float), name
        assert described[name]["quality_param"] == q
        assert set(described[name]["params"]) == set(cls.param_map())
    assert available()["exact"].quality_param is None
    assert available()["polygonal_shadow_map"].quality_param == "resolution"


@pytest.mark.parametrize("quality", ["missing", "mode"])
def test_registration_refuses_a_quality_parameter_that_is_not_a_numeric_parameter(quality):
    from methods.interface import Method, Param
    from methods.registry import register

    class Bad(Method):
        name = "bad_quality"
        title = citation = "test"
        params = (Param("mode", "a", "render", "a string parameter", str),)
        quality_param = quality

        def render(self, ctx):
            raise AssertionError

    with pytest.raises(RuntimeError, match=f"bad_quality.*quality_param {quality!r}"):
        register(Bad)
