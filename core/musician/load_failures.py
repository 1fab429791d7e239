"""Why a plugin did not load: the one line, and the hint, for each way its entry point, its
import or its ``register_components`` hook can fail (:class:`musician.registry.PluginRegistry`
marks the plugin broken with them).

An exception in the plugin's own code says where it was raised (``[raised at FILE:LINE in
FUNC]``, the innermost frame of the plugin's package) and to fix that code; a missing third-party
module says to reinstall; an entry point naming no module, or a function instead of a module, or
a hook without ``@musician.hookimpl``, says what to write in ``pyproject.toml`` or the module.
"""

from __future__ import annotations

import importlib.metadata as md
import re
import types
from pathlib import Path
from typing import Any

from musician import extras, hookspecs
from musician.errors import MusicianError, PluginError, exception_line

CORE_DISTRIBUTION = "musician"
"""The distribution of musician itself (and of its built-in plugins)."""


def load_failure(exc: BaseException, ep: md.EntryPoint, distribution: str,
                 imported: bool) -> tuple[str, str, str]:
    """``(status, reason, hint)`` of a plugin whose import (``imported`` False) or registration
    raised ``exc``: a registration error as it says; a missing optional module as
    ``"needs"``; an entry point naming no module as such; else the exception with where the
    plugin's own code raised it, and whether to fix that code or reinstall a dependency."""
    if isinstance(exc, MusicianError):
        return "broken", exc.message, exc.hint or "fix the plugin's register_components hook"
    if isinstance(exc, ModuleNotFoundError):
        needs = extras.extra_of_missing_import(exc)
        if needs:
            return "needs", needs, ""
        if not imported and _missing_entry_module(exc, ep):
            return "broken", (f"the entry point {ep.name} = {ep.value!r} of distribution "
                              f"{distribution!r} names a module that does not exist "
                              f"({exception_line(exc, 120)})"), \
                "check [project.entry-points.musician] in its pyproject.toml, then reinstall it"
    where = _raised_in_plugin(exc, _package(ep))
    reason = f"{type(exc).__name__}: {exception_line(exc, 200)}" + (f" [raised at {where}]" if where else "")
    if isinstance(exc, ModuleNotFoundError) and not _inside(exc.name, _package(ep)):
        return "broken", reason, "reinstall it (a dependency may be missing)"
    return "broken", reason, "fix the plugin's code (`musician --debug ...` shows the traceback)"


def _package(ep: md.EntryPoint) -> str:
    """The top-level package (or module) of the entry point's module: the plugin's own code."""
    return ep.module.partition(".")[0]


def _inside(module: str | None, package: str) -> bool:
    return bool(module) and (module == package or module.startswith(package + "."))


def _missing_entry_module(exc: ModuleNotFoundError, ep: md.EntryPoint) -> bool:
    """True if the missing module is the entry point's module or a package above it, not found
    by the import machinery itself (no frame of the plugin's code imported it)."""
    missing = exc.name or ""
    names_it = ep.module == missing or ep.module.startswith(missing + ".")
    return bool(missing) and names_it and _plugin_frame(exc.__traceback__, _package(ep)) is None


def _plugin_frame(tb: types.TracebackType | None, package: str) -> types.TracebackType | None:
    """The innermost traceback entry whose frame runs a module of ``package``, or None."""
    found = None
    while tb is not None:
        if _inside(tb.tb_frame.f_globals.get("__name__"), package):
            found = tb
        tb = tb.tb_next
    return found


def _raised_in_plugin(exc: BaseException, package: str) -> str | None:
    """``file.py:line in function`` (:func:`musician.failures.raised_at`) of the innermost frame
    of the plugin's own code on ``exc``'s traceback, or None (a SyntaxError's message names its
    file and line itself)."""
    from musician.failures import raised_at

    frame = _plugin_frame(exc.__traceback__, package)
    if frame is not None:
        return raised_at(types.TracebackType(None, frame.tb_frame, frame.tb_lasti, frame.tb_lineno))
    return None


def no_hook_error(ep: md.EntryPoint, loaded: Any, distribution: str) -> PluginError:
    """Why the entry point's object holds no register_components hook: the value names a
    function (``module:function``), the function lacks ``@musician.hookimpl``, or there is none."""
    if ep.attr:
        return PluginError(f"the entry point {ep.name} = {ep.value!r} of distribution "
                           f"{distribution!r} names {ep.attr!r}, not a module; its value must "
                           "name the module that holds the @musician.hookimpl register_components",
                           hint=f'write {ep.name} = "{ep.module}" under [project.entry-points.musician] '
                                "in its pyproject.toml, then reinstall it")
    function = getattr(loaded, "register_components", None)
    if callable(function):
        code = getattr(function, "__code__", None)
        at = f" ({Path(code.co_filename).name}:{code.co_firstlineno})" if code else ""
        return PluginError(f"its register_components{at} is not marked as a hook",
                           hint="decorate it with @musician.hookimpl")
    return PluginError(f"module {ep.module!r} implements no register_components hook",
                       hint="define `@musician.hookimpl def register_components(registrar)` in "
                            "the entry point's module")


def distributions_without_plugins() -> list[str]:
    """For each installed distribution that requires musician but declares no entry point in
    the group ``musician``, a sentence saying so (with the groups it does declare)."""
    out, seen = [], set()
    for dist in md.distributions():
        name = dist.metadata["Name"] or ""
        if name in seen or _normalise(name) == CORE_DISTRIBUTION:
            continue
        seen.add(name)
        if not any(_normalise(_requirement_name(r)) == CORE_DISTRIBUTION for r in dist.requires or ()):
            continue
        groups = sorted({ep.group for ep in dist.entry_points})
        if hookspecs.PROJECT_NAME in groups:
            continue
        declared = f" (it declares {', '.join(repr(g) for g in groups)})" if groups else ""
        out.append(f"distribution {name!r} requires musician but declares no entry point in "
                   f"the group 'musician'{declared}")
    return out


def _requirement_name(requirement: str) -> str:
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    return match.group(1) if match else ""


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()
