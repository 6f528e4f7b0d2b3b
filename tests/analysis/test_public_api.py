"""Every name backend.analysis re-exports resolves to a real object."""

from __future__ import annotations

import backend.analysis as analysis


def test_every_exported_name_resolves() -> None:
    assert analysis.__all__
    for name in analysis.__all__:
        assert getattr(analysis, name) is not None, name


def test_unknown_names_raise_attribute_error() -> None:
    try:
        analysis.no_such_analysis  # noqa: B018
    except AttributeError as err:
        assert "no_such_analysis" in str(err)
    else:
        raise AssertionError("expected AttributeError")
