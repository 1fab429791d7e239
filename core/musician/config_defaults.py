"""The strict check of a plugin's config dataclass's defaults, run when the plugin loads.

A default of the wrong type (``"8"`` for an int) or outside its ``Range`` is the default's fault,
named as such (class, field, value, what was expected), before any ``--set`` value or learner
setting is applied. Unlike :func:`musician.config.coerce`, which parses ``--set`` strings, the
check is strict: a string is no number and a bool no int; an int is a float.
"""

from __future__ import annotations

import dataclasses
import numbers
import types
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from musician.errors import PluginError, exception_line, shorten, with_article


def check_config_defaults(cls: type) -> Any:
    """The config dataclass ``cls`` built from its bare defaults; PluginError naming the class,
    the field, its default and what is wrong with it: the defaults do not build, a default is
    not of its field's type (:func:`config_default_problem`), or lies outside its ``Range``."""
    from musician.domains import domain_fields
    from musician.errors import ConfigError

    try:
        config = cls()
    except Exception as exc:  # its __post_init__ refuses its own defaults
        text = exc.message if isinstance(exc, ConfigError) else f"{type(exc).__name__}: {exception_line(exc, 200)}"
        raise PluginError(f"the defaults of config {cls.__name__} do not build: {text}",
                          hint=f"fix the defaults of {cls.__name__} (or its __post_init__)") from exc
    problem = config_default_problem(config)
    if problem is not None:
        raise PluginError(problem, hint="give the field a default of its annotated type (only "
                                        "--set values are parsed from strings), or change the annotation")
    for fd in domain_fields(cls):
        value = _dotted_value(config, fd.key)
        try:
            fd.domain.check(fd.key, value)
        except ConfigError:
            raise PluginError(f"the default of {cls.__name__}.{fd.key} ({shorten(repr(value))}) is "
                              f"outside its range {fd.domain.describe()}",
                              hint=f"give {cls.__name__}.{fd.key} a default in its range, or "
                                   "widen the Range") from None
    return config


def config_default_problem(config: Any, prefix: str = "") -> str | None:
    """Why a field of the config instance ``config`` (its bare defaults) is not of its annotated
    type, naming the class, field, value and expected type; ``None`` when each is. Strict, unlike
    :func:`musician.config.coerce`, which parses ``--set`` strings: ``"8"`` is no int, ``True`` is
    no int here, an int is a float; a nested config dataclass is checked field by field."""
    hints = get_type_hints(type(config))
    label = prefix or type(config).__name__
    for f in dataclasses.fields(config):
        value, hint = getattr(config, f.name), hints[f.name]
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            problem = config_default_problem(value, f"{label}.{f.name}")
            if problem is not None:
                return problem
        elif not _fits(value, hint):
            return (f"the default of {label}.{f.name} is {with_article(type(value).__name__)} "
                    f"({shorten(repr(value))}), expected {_hint_name(hint)}")
    return None


def _fits(value: Any, hint: Any) -> bool:
    """Whether ``value`` is of type ``hint`` as a config default must be (see
    :func:`config_default_problem`); a hint this check does not know passes."""
    origin, args = get_origin(hint), get_args(hint)
    if hint is Any:
        return True
    if hint is type(None):
        return value is None
    if origin in (Union, types.UnionType):
        return any(_fits(value, arg) for arg in args)
    if origin is Literal:
        return any(value == arg and type(value) is type(arg) for arg in args)
    if origin in (tuple, list):
        if not isinstance(value, (tuple, list)):
            return False
        if origin is tuple and args and args[-1] is not Ellipsis:
            return len(args) == len(value) and all(map(_fits, value, args))
        return all(_fits(item, args[0] if args else Any) for item in value)
    if hint is bool:
        return isinstance(value, bool)
    if hint in (int, float):
        wanted = numbers.Integral if hint is int else numbers.Real
        return isinstance(value, wanted) and not isinstance(value, bool)
    if isinstance(origin, type):  # dict[str, float], Mapping[...]: the container only
        return isinstance(value, origin)
    return isinstance(value, hint) if isinstance(hint, type) else True


def _hint_name(hint: Any) -> str:
    if isinstance(hint, type) and get_origin(hint) is None:
        return hint.__name__
    return str(hint).replace("typing.", "")


def _dotted_value(config: Any, key: str) -> Any:
    for part in key.split("."):
        config = getattr(config, part)
    return config
