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
