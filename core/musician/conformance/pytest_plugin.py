"""pytest plugin (entry point ``pytest11``): the conformance kit inside any test suite.

Besides :func:`musician.conformance.parametrize_with_checks`, a test can ask for the kit with a
marker and the ``musician_check`` fixture::

    @pytest.mark.musician_plugin("drum_pad")
    def test_drum_pad(musician_check):
        musician_check()
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "musician_plugin(name): run the musician conformance "
                                       "checks of plugin NAME through the musician_check fixture")


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    marker = metafunc.definition.get_closest_marker("musician_plugin")
    if marker is None or "musician_check" not in metafunc.fixturenames:
        return
    from musician.conformance import parametrize_with_checks

    mark = parametrize_with_checks(marker.args[0])
    argnames, argvalues = mark.args[0], mark.args[1]
    metafunc.parametrize("musician_check", argvalues, ids=mark.kwargs.get("ids"))
    del argnames
