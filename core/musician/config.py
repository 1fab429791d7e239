"""Typed plugin configuration: a dataclass, overridden from a TOML/JSON file and ``--set k=v``.

Keys of nested dataclasses are dotted (``ppo.learning_rate``). An unknown key lists the valid
ones; a value of the wrong type names the key and the expected type. Both raise
:class:`~musician.errors.ConfigError`.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import math
import tomllib
import types
from pathlib import Path
from typing import Any, Literal, Mapping, Union, get_args, get_origin, get_type_hints

from musician.domains import Range, check_domains, domain_fields
from musician.errors import ConfigError, file_problem, shorten

MAX_CONFIG_FILE_BYTES = 1_000_000
"""A config file larger than this is refused (a config is a few kilobytes)."""
MAX_CONFIG_DEPTH = 8
"""A config file nested deeper than this is refused (configs nest two or three levels)."""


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
    problem = file_problem(path)
    if problem:
        raise ConfigError(f"config file {str(path)!r} {problem}")
    if path.suffix.lower() not in (".json", ".toml"):
        raise ConfigError(f"config file {str(path)!r} is neither .toml nor .json")
    size = path.stat().st_size
    if size > MAX_CONFIG_FILE_BYTES:
        raise ConfigError(f"config file {str(path)!r} is {size} bytes, more than a config can be "
                          f"({MAX_CONFIG_FILE_BYTES} bytes at most)")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark, as Notepad writes, is no error
        if path.suffix.lower() == ".json":
            data = json.loads(text, parse_constant=_refuse_constant,
                              object_pairs_hook=_refuse_duplicates)
        else:
            data = tomllib.loads(text)
    except _DuplicateKey as exc:
        raise ConfigError(f"config file {str(path)!r} gives key {shorten(repr(exc.key))} twice",
                          hint="give each key once (JSON would silently keep the last)") from None
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid: "
                          f"{' '.join(str(exc).split())[:200]}") from None
    except RecursionError:
        raise ConfigError(f"config file {str(path)!r} is nested too deeply "
                          f"({MAX_CONFIG_DEPTH} levels at most)") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a table/object of keys")
    if _depth(data) > MAX_CONFIG_DEPTH:
        raise ConfigError(f"config file {str(path)!r} is nested too deeply "
                          f"({MAX_CONFIG_DEPTH} levels at most)")
    return data


class _DuplicateKey(Exception):
    """A JSON object of a config file names ``key`` twice (raised by :func:`_refuse_duplicates`)."""

    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _refuse_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object as a dict, as ``json`` makes it, but :class:`_DuplicateKey` for a key given
    twice, which ``json`` would silently take the last of (TOML refuses it; so does this)."""
    data: dict[str, Any] = {}
    for key, value in pairs:
        if key in data:
            raise _DuplicateKey(key)
        data[key] = value
    return data


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (write numbers, or a string such as \"-inf\")")


def _depth(value: Any, level: int = 0) -> int:
    """Nesting depth of dicts and lists (iterative: a deep file cannot exhaust the stack)."""
    deepest, stack = level, [(value, level)]
    while stack:
        item, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_CONFIG_DEPTH:
            break
        if isinstance(item, dict):
            stack.extend((v, d + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, d + 1) for v in item)
    return deepest


def parse_set_options(items: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``["a=1", "b.c=x"]`` to ``{"a": "1", "b.c": "x"}`` (values stay strings). ConfigError
    for a key given twice: the last would silently replace the first, unchecked."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {_got(item)}")
        key = key.strip()
        if key in out:
            raise ConfigError(f"--set {_got(key)} is given twice ({_got(out[key])} and "
                              f"{_got(value.strip())})", hint="give it once")
        out[key] = value.strip()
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


def empty_tables(data: Mapping[str, Any], prefix: str = "") -> list[str]:
    """The dotted names of the empty tables (mappings) in ``data``, which :func:`flatten` drops."""
    names: list[str] = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            names += empty_tables(value, f"{prefix}{key}.") if value else [f"{prefix}{key}"]
    return names


def build_config(cls: type, *layers: Mapping[str, Any], plugin: str | None = None) -> Any:
    """An instance of ``cls`` with each layer of (dotted or nested) overrides applied in order.

    String values (from ``--set``) are parsed to the field's type; other values are checked.
    ``plugin`` (its name, when known) goes into the hint of an out-of-range error.
    """
    merged: dict[str, Any] = {}
    flat_layers = [flatten(layer) for layer in layers]
    for flat in flat_layers:
        merged.update(flat)
    keys = valid_keys(cls)
    for key in merged:
        if key not in keys:
            raise ConfigError(f"unknown config key {_got(key)}; "
                              f"{_valid_keys_text(cls, key, plugin)}")
    for layer in layers:  # an empty table flattens to nothing: it must still name a section
        for table in empty_tables(layer):
            if table in keys:  # a key given a table where it takes a value
                raise ConfigError(f"config key {_got(table)} is given an empty table",
                                  hint="give it a value")
            if not any(k.startswith(table + ".") for k in keys):
                raise ConfigError(f"unknown config table {_got(table)} (it is empty); "
                                  f"{_valid_keys_text(cls, table, plugin)}")
    for flat in flat_layers[:-1]:  # a value a later layer replaces is checked all the same
        _build(cls, flat, "", plugin, construct=False)
    config = _build(cls, merged, "", plugin)
    check_domains(config, plugin=plugin)
    return config


LISTED_KEYS = 20
"""Configs with at most this many keys list them all in an unknown-key error; larger ones name
the nearest keys and point to ``--keys`` (an error stays one readable line)."""


def _valid_keys_text(cls: type, key: str, plugin: str | None) -> str:
    """What an unknown-key error says of the valid keys: all of them (with their domains) for a
    small config, else the nearest few and where the whole list is."""
    import difflib

    keys = valid_keys(cls)
    if len(keys) <= LISTED_KEYS:
        return f"valid keys: {describe_keys(cls)}"
    near = difflib.get_close_matches(key, keys, n=5, cutoff=0.6)
    where = f"`musician run --plugin {plugin} --keys`" if plugin else "`musician run --keys`"
    told = f"the nearest: {describe_keys(cls, near)}; " if near else ""
    return f"{told}{where} lists all {len(keys)} valid keys with their ranges"


def describe_keys(cls: type, keys: list[str] | None = None) -> str:
    """Every key of ``cls`` (or those of ``keys``), those with a declared domain with it:
    ``a (float in (0, 1]), b``."""
    domains = {fd.key: fd for fd in domain_fields(cls)}
    parts = []
    for key in (valid_keys(cls) if keys is None else keys):
        fd = domains.get(key)
        parts.append(f"{key} ({_type_name(fd.hint)} in {fd.domain.describe()})"
                     if fd and fd.declared else key)
    return ", ".join(parts)


def key_table(cls: type, config: Any | None = None) -> list[tuple[str, str, str, str]]:
    """``(key, type, default, domain)`` of every key of ``cls`` (for ``musician run --keys``)."""
    config = config if config is not None else cls()
    domains = {fd.key: fd for fd in domain_fields(cls)}
    hints = {**_flat_hints(cls)}
    rows = []
    for key in valid_keys(cls):
        value: Any = config
        for part in key.split("."):
            value = getattr(value, part)
        fd = domains.get(key)
        rows.append((key, _type_name(hints[key]), json.dumps(_jsonable(value)),
                     fd.domain.describe() if fd else ""))
    return rows


def _flat_hints(cls: type, prefix: str = "") -> dict[str, Any]:
    hints = get_type_hints(cls)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if _is_dataclass_type(hint):
            out.update(_flat_hints(hint, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = hint
    return out


def _build(cls: type, values: Mapping[str, Any], prefix: str, plugin: str | None = None,
           construct: bool = True) -> Any:
    """``cls`` from the dotted ``values`` under ``prefix``, each value coerced to its field's
    type and checked against its domain; ``construct=False`` only checks them (one layer of
    overrides on its own: the config is built once, from all layers) and returns None."""
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        dotted = prefix + f.name
        if _is_dataclass_type(hint):
            sub = {k: v for k, v in values.items() if k.startswith(dotted + ".")}
            if sub:
                kwargs[f.name] = _build(hint, values, dotted + ".", plugin, construct)
        elif dotted in values:
            kwargs[f.name] = coerce(values[dotted], hint, dotted)
            _field_domain(cls, f.name, hint).check(dotted, kwargs[f.name], plugin)
    if not construct:
        return None
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise ConfigError(f"invalid configuration: {type(exc).__name__}: "
                          f"{shorten(str(exc), 200)}") from None


def _field_domain(cls: type, name: str, hint: Any) -> Range:
    """The declared domain of field ``name`` of ``cls``; FINITE for an undeclared float."""
    for fd in domain_fields(cls):
        if fd.key == name:
            return fd.domain if fd.declared or "float" in str(fd.hint) else Range(finite=False)
    return Range(finite=False)


def to_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as a nested dict of strict JSON (a non-finite float, which only a
    field that admits it can hold, becomes the string ``"inf"``/``"-inf"``, which reads back)."""
    return _jsonable(json.loads(json.dumps(dataclasses.asdict(config), default=_json_default)))


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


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


def plain_number(text: str) -> bool:
    """True for a number written with ASCII characters and no ``_`` (Python's ``int`` and
    ``float`` also read other scripts' digits and ``1_000``, which a config should not)."""
    return text.isascii() and "_" not in text


def _got(value: Any) -> str:
    """``value`` as an error line says what it got: its repr, cut to 40 characters and its
    length when longer (:func:`~musician.errors.shorten`), so that the line stays short. A
    TOML date or time is shown as TOML writes it (``1979-05-27``), not as Python's repr."""
    if isinstance(value, (dt.date, dt.time)):  # a datetime is a date
        return shorten(value.isoformat())
    try:
        text = repr(value)
    except ValueError:  # an int of more digits than Python writes (sys.get_int_max_str_digits)
        if isinstance(value, int):
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        return f"a {type(value).__name__} too large to write out"
    return shorten(text)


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
        raise ConfigError(f"config key {key!r} expects {_type_name(hint)}, got {_got(value)}")
    if origin is Literal:
        for arg in args:
            if value == arg or (isinstance(value, str) and str(arg) == value):
                return arg
        raise ConfigError(f"config key {key!r} expects one of {list(args)}, got {_got(value)}")
    if origin in (tuple, list):
        if isinstance(value, str):
            text = value.strip()
            try:
                parsed = json.loads(text) if text.startswith("[") else [v for v in text.split(",") if v.strip()]
            except json.JSONDecodeError:
                raise ConfigError(f"config key {key!r} expects a list, got {_got(value)}") from None
            value = parsed
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {key!r} expects a list, got {_got(value)}")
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
        raise ConfigError(f"config key {key!r} expects a boolean (true/false), got {_got(value)}")
    if hint is int:
        if isinstance(value, bool):
            raise ConfigError(f"config key {key!r} expects an integer, got {_got(value)}")
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str) and plain_number(value):
            try:
                return int(value)
            except ValueError:
                pass
            try:  # "2.0" is 2, as 2.0 in a config file is
                number = float(value)
            except ValueError:
                number = math.nan
            if number.is_integer():
                return int(number)
        raise ConfigError(f"config key {key!r} expects an integer, got {_got(value)}")
    if hint is float:
        if isinstance(value, bool):
            raise ConfigError(f"config key {key!r} expects a number, got {_got(value)}")
        if isinstance(value, (int, float)):
            try:
                return float(value)
            except OverflowError:  # an integer of 10^309 or more (a JSON or TOML file)
                raise ConfigError(f"config key {key!r} expects a number a float can hold (below "
                                  f"about 1.8e308), got {_got(value)}") from None
        if isinstance(value, str) and plain_number(value):
            try:
                return float(value)
            except ValueError:
                pass
        raise ConfigError(f"config key {key!r} expects a number, got {_got(value)}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"config key {key!r} expects a string, got {_got(value)}")
    if hint is Path:
        if isinstance(value, (str, Path)):
            return Path(value)
        raise ConfigError(f"config key {key!r} expects a path, got {_got(value)}")
    if isinstance(hint, type) and isinstance(value, hint):
        return value
    raise ConfigError(f"config key {key!r} expects {_type_name(hint)}, got {_got(value)}")


__all__ = ["valid_keys", "read_config_file", "parse_set_options", "build_config", "to_dict",
           "coerce", "flatten", "describe_keys", "key_table"]

