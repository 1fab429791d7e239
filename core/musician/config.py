"""Typed plugin configuration: a dataclass, overridden from a TOML/JSON file and ``--set k=v``.

Keys of nested dataclasses are dotted (``ppo.learning_rate``). An unknown key lists the valid
ones; a value of the wrong type names the key and the expected type. Both raise
:class:`~musician.errors.ConfigError`.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
from pathlib import Path
from typing import Any, Literal, Mapping, Union, get_args, get_origin, get_type_hints

from musician.errors import ConfigError


def valid_keys(cls: type) -> list[str]:
    """Every settable key of a config dataclass, dotted for nested dataclasses."""
    keys: list[str] = []
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if _is_dataclass_type(hint):
            keys.extend(f"{f.name}.{k}" for k in valid_keys(hint))
        else:
            keys.append(f.name)
    return keys


def read_config_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML or JSON config file into a (possibly nested) dict."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        elif path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            raise ConfigError(f"config file {str(path)!r} is neither .toml nor .json")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a table/object of keys")
    return data


def parse_set_options(items: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``["a=1", "b.c=x"]`` to ``{"a": "1", "b.c": "x"}`` (values stay strings)."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict to dotted keys."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
    return flat


def build_config(cls: type, *layers: Mapping[str, Any]) -> Any:
    """An instance of ``cls`` with each layer of (dotted or nested) overrides applied in order.

    String values (from ``--set``) are parsed to the field's type; other values are checked.
    """
    merged: dict[str, Any] = {}
    for layer in layers:
        merged.update(flatten(layer))
    keys = valid_keys(cls)
    for key in merged:
        if key not in keys:
            raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(keys)}")
    return _build(cls, merged, "")


def _build(cls: type, values: Mapping[str, Any], prefix: str) -> Any:
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        dotted = prefix + f.name
        if _is_dataclass_type(hint):
            sub = {k: v for k, v in values.items() if k.startswith(dotted + ".")}
            if sub:
                kwargs[f.name] = _build(hint, values, dotted + ".")
        elif dotted in values:
            kwargs[f.name] = coerce(values[dotted], hint, dotted)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"invalid configuration: {exc}") from None


def to_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as a JSON-ready nested dict."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=_json_default))


def _json_default(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot serialise {type(value).__name__}")


def _is_dataclass_type(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def coerce(value: Any, hint: Any, key: str) -> Any:
    """``value`` as type ``hint``; ConfigError naming ``key`` and the expected type otherwise."""
    origin = get_origin(hint)
    args = get_args(hint)
    if origin in (Union, types.UnionType):
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            if type(None) in args:
                return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, key)
            except ConfigError as exc:
                errors.append(exc)
        raise ConfigError(f"config key {key!r} expects {_type_name(hint)}, got {value!r}")
    if origin is Literal:
        for arg in args:
            if value == arg or (isinstance(value, str) and str(arg) == value):
                return arg
        raise ConfigError(f"config key {key!r} expects one of {list(args)}, got {value!r}")
    if origin in (tuple, list):
        if isinstance(value, str):
            text = value.strip()
            try:
                parsed = json.loads(text) if text.startswith("[") else [v for v in text.split(",") if v.strip()]
            except json.JSONDecodeError:
                raise ConfigError(f"config key {key!r} expects a list, got {value!r}") from None
            value = parsed
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {key!r} expects a list, got {value!r}")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], key) for v in value)
        if origin is tuple and args:
            if len(args) != len(value):
                raise ConfigError(f"config key {key!r} expects {len(args)} values, got {len(value)}")
            return tuple(coerce(v, a, key) for v, a in zip(value, args))
        item = args[0] if args else Any
        return origin(coerce(v, item, key) for v in value)
    if hint is Any:
        return value
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "on", "false", "0", "no", "off"):
            return value.lower() in ("true", "1", "yes", "on")
        raise ConfigError(f"config key {key!r} expects a boolean (true/false), got {value!r}")
    if hint is int:
        if isinstance(value, bool):
            raise ConfigError(f"config key {key!r} expects an integer, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
        raise ConfigError(f"config key {key!r} expects an integer, got {value!r}")
    if hint is float:
        if isinstance(value, bool):
            raise ConfigError(f"config key {key!r} expects a number, got {value!r}")
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ConfigError(f"config key {key!r} expects a number, got {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"config key {key!r} expects a string, got {value!r}")
    if hint is Path:
        if isinstance(value, (str, Path)):
            return Path(value)
        raise ConfigError(f"config key {key!r} expects a path, got {value!r}")
    if isinstance(hint, type) and isinstance(value, hint):
        return value
    raise ConfigError(f"config key {key!r} expects {_type_name(hint)}, got {value!r}")


__all__ = ["valid_keys", "read_config_file", "parse_set_options", "build_config", "to_dict",
           "coerce", "flatten"]

