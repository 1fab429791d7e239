"""The conformance kit: checks any plugin author runs.

``check_plugin(name)`` returns one :class:`CheckResult` per check that applies to what the plugin
declares (see :mod:`musician.conformance.checks`). In pytest, two lines test a plugin::

    from musician.conformance import parametrize_with_checks

    @parametrize_with_checks("drum_pad")
    def test_drum_pad(check):
        check()

``musician check --plugin NAME`` prints the same checks, one line each; ``musician check --list``
prints every check with what it guards. Static checks (registration, config, metric specs, the
audio model, the model loading in its backend) run first; the pipeline checks share one small run.
A check whose prerequisite failed is reported as ``not run`` with the cause in a few words; the
cause itself is reported in full by the one check that guards it.
"""

from __future__ import annotations

import atexit
import functools
import logging
import shutil
from dataclasses import dataclass
from typing import Callable, Iterator

from musician.conformance.checks import (
    CheckSpec,
    all_checks,
    generate_checks,
    new_context,
)
from musician.conformance.context import CheckContext, CheckSkipped, NotRun, describe
from musician.registry import PluginRegistry

log = logging.getLogger(__name__)

NOTHING_TO_CHECK = ("the plugin registers no component, config or backend, so there is nothing "
                    "to check (hint: its register_components must call registrar.config(...), "
                    "registrar.instrument(...), ... or registrar.backend(...))")
"""The failure of a plugin that loads but registers nothing the kit checks."""


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check: ``status`` is ``"passed"``, ``"failed"``, ``"skipped"`` or
    ``"not run"`` (something it needs failed; ``reason`` says what)."""

    name: str
    status: str
    reason: str = ""


def run_check(spec: CheckSpec, ctx: CheckContext, specs: dict[str, CheckSpec] | None = None) -> CheckResult:
    """Run one check (its prerequisites first, each once per context) and return its result."""
    if spec.name in ctx.outcomes:
        return ctx.outcomes[spec.name]
    specs = specs if specs is not None else {s.name: s for s in generate_checks(ctx.info)}
    for need in spec.needs:
        prerequisite = run_check(specs[need], ctx, specs) if need in specs else None
        if prerequisite is not None and prerequisite.status in ("failed", "not run"):
            reason = f"{need} failed" if prerequisite.status == "failed" else prerequisite.reason
            result = CheckResult(spec.name, "not run", reason)
            ctx.outcomes[spec.name] = result
            return result
    try:
        spec.function(ctx)
    except CheckSkipped as exc:
        result = CheckResult(spec.name, "skipped", describe(exc))
    except NotRun as exc:
        result = CheckResult(spec.name, "not run", describe(exc))
    except Exception as exc:  # a failing check reports; the kit goes on
        log.debug("check %s failed", spec.name, exc_info=True)
        result = CheckResult(spec.name, "failed", describe(exc))
    else:
        result = CheckResult(spec.name, "passed")
    ctx.outcomes[spec.name] = result
    return result


def iter_checks(name: str, registry: PluginRegistry | None = None) -> Iterator[CheckResult]:
    """Run each check of plugin ``name`` (static ones first) and yield its result as it completes."""
    registry = registry or PluginRegistry()
    info = registry.load(name)
    if info.status != "ok":
        reason = info.reason + (f" (hint: {info.hint})" if info.hint else "")
        yield CheckResult("plugin_loads", "failed", f"plugin {name!r} does not load: {reason}")
        return
    yield CheckResult("plugin_loads", "passed")
    specs = generate_checks(info)
    if not specs:  # nothing to check is no pass
        yield CheckResult("components_registered", "failed", NOTHING_TO_CHECK)
        return
    ctx = new_context(registry, info)
    by_name = {s.name: s for s in specs}
    try:
        for spec in specs:
            yield run_check(spec, ctx, by_name)
    finally:
        ctx.close()
        shutil.rmtree(ctx.workdir, ignore_errors=True)


def check_plugin(name: str, registry: PluginRegistry | None = None) -> list[CheckResult]:
    """One result per check of plugin ``name`` (passed, failed, skipped or not run, with the
    reason)."""
    return list(iter_checks(name, registry))


def list_checks() -> list[tuple[str, str, str]]:
    """``(name, stage, what it guards)`` for every check of the kit, in the order they run."""
    return [("plugin_loads", "static", "The plugin imports and registers without error (config "
             "fields with defaults, valid check_overrides keys, valid names).")] + [
        (s.name, s.stage, s.guards) for s in all_checks()]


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
    """A pytest decorator: one test per check of plugin ``name``; the test calls ``check()``.

    A failed check fails its test with the check's reason; a check that does not apply, or whose
    prerequisite failed, is skipped with the reason."""
    import pytest

    registry = PluginRegistry()
    info = registry.load(name)
    if info.status != "ok":
        reason = info.reason + (f" (hint: {info.hint})" if info.hint else "")
        return _one_failing_test("plugin_loads", f"plugin {name!r} does not load: {reason}")
    if not generate_checks(info):
        return _one_failing_test("components_registered", NOTHING_TO_CHECK)
    params = []
    for spec in generate_checks(info):
        def bound(spec=spec) -> None:
            ctx = _shared_context(name)
            assert ctx is not None
            result = run_check(spec, ctx)
            if result.status == "failed":
                raise AssertionError(result.reason)
            if result.status in ("skipped", "not run"):
                pytest.skip(f"{result.status}: {result.reason}")
        params.append(pytest.param(bound, id=spec.name))
    return pytest.mark.parametrize("check", params)


def _one_failing_test(name: str, reason: str) -> Callable:
    """A pytest parametrization of one test, ``name``, that fails with ``reason``."""
    import pytest

    def failing() -> None:
        raise AssertionError(reason)

    return pytest.mark.parametrize("check", [failing], ids=[name])


__all__ = ["CheckResult", "check_plugin", "iter_checks", "list_checks", "parametrize_with_checks",
           "run_check"]
