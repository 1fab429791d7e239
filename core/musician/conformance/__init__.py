"""The conformance kit: checks any plugin author runs.

``check_plugin(name)`` returns one :class:`CheckResult` per check that applies to what the plugin
declares (see :mod:`musician.conformance.checks`). In pytest, two lines test a plugin::

    from musician.conformance import parametrize_with_checks

    @parametrize_with_checks("drum_pad")
    def test_drum_pad(check):
        check()

``musician check --plugin NAME`` prints the same checks, one line each.
"""

from __future__ import annotations

import atexit
import functools
import logging
import shutil
import traceback
from dataclasses import dataclass
from typing import Callable, Iterator

from musician.conformance.checks import CheckContext, CheckSkipped, generate_checks, new_context
from musician.errors import MusicianError
from musician.registry import PluginRegistry

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check: ``status`` is ``"passed"``, ``"failed"`` or ``"skipped"``."""

    name: str
    status: str
    reason: str = ""


def _reason(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    if not isinstance(exc, (AssertionError, MusicianError, CheckSkipped)):
        text = f"{type(exc).__name__}: {text}"
        frames = traceback.extract_tb(exc.__traceback__)
        if frames:
            last = frames[-1]
            text += f" (at {last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
    return " ".join(text.split())[:500]


def iter_checks(name: str, registry: PluginRegistry | None = None) -> Iterator[CheckResult]:
    """Run each check of plugin ``name`` and yield its result as it completes."""
    registry = registry or PluginRegistry()
    info = registry.load(name)
    if info.status != "ok":
        yield CheckResult("plugin_loads", "failed", info.reason)
        return
    yield CheckResult("plugin_loads", "passed")
    ctx = new_context(registry, info)
    try:
        for check_name, check in generate_checks(info):
            try:
                check(ctx)
            except CheckSkipped as exc:
                yield CheckResult(check_name, "skipped", _reason(exc))
            except Exception as exc:  # a failing check reports; the kit goes on
                log.debug("check %s failed", check_name, exc_info=True)
                yield CheckResult(check_name, "failed", _reason(exc))
            else:
                yield CheckResult(check_name, "passed")
    finally:
        ctx.close()
        shutil.rmtree(ctx.workdir, ignore_errors=True)


def check_plugin(name: str, registry: PluginRegistry | None = None) -> list[CheckResult]:
    """One result per check of plugin ``name`` (passed, failed or skipped, with the reason)."""
    return list(iter_checks(name, registry))


@functools.lru_cache(maxsize=None)
def _shared_context(name: str) -> CheckContext | None:
    """One context per plugin for a whole pytest session (the pipeline runs once), removed at
    interpreter exit."""
    registry = PluginRegistry()
    info = registry.load(name)
    if info.status != "ok":
        return None
    ctx = new_context(registry, info)

    def cleanup() -> None:
        ctx.close()
        shutil.rmtree(ctx.workdir, ignore_errors=True)

    atexit.register(cleanup)
    return ctx


def parametrize_with_checks(name: str) -> Callable:
    """A pytest decorator: one test per check of plugin ``name``; the test calls ``check()``."""
    import pytest

    registry = PluginRegistry()
    info = registry.load(name)
    if info.status != "ok":
        reason = info.reason

        def broken() -> None:
            raise AssertionError(f"plugin {name!r} does not load: {reason}")

        return pytest.mark.parametrize("check", [broken], ids=["plugin_loads"])
    params = []
    for check_name, check in generate_checks(info):
        def bound(check=check) -> None:
            ctx = _shared_context(name)
            assert ctx is not None
            try:
                check(ctx)
            except CheckSkipped as exc:
                pytest.skip(str(exc))
        params.append(pytest.param(bound, id=check_name))
    return pytest.mark.parametrize("check", params)


__all__ = ["CheckResult", "check_plugin", "iter_checks", "parametrize_with_checks"]
