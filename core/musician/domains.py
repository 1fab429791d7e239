"""Domains of numeric config fields: declared once per field, checked by the config builder.

A plugin's config dataclass declares the values a numeric field may take with
:class:`typing.Annotated`::

    from typing import Annotated
    from musician.domains import Range

    @dataclass
    class MyConfig:
        timestep_s: Annotated[float, Range(gt=0, le=0.005)] = 0.002
        batch_size: Annotated[int, Range(ge=1, le=4096)] = 16
        gains: Annotated[tuple[float, ...], Range(ge=0, le=1, min_items=1, max_items=8)] = (0.5,)

:func:`musician.config.build_config` refuses a value outside its domain with one line naming
the key, the domain and the value (:class:`~musician.errors.ConfigError`, exit 2). A range on a
tuple or list applies to every item. A float field without a domain must still be finite. The
upper bounds are there to keep a run within the memory and time of a small machine (2 cores,
24 GiB): a value that would need more is refused before any work starts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from decimal import Decimal
from typing import Annotated, Any, get_args, get_origin, get_type_hints

from musician.errors import ConfigError, shorten

SEED_LIMIT = 2 ** 63
"""Seeds lie in ``[0, SEED_LIMIT)`` (numpy's Generators and torch take 64-bit signed seeds; a
plugin handing one to a library that takes 32-bit seeds only, such as numpy's legacy
``np.random.seed`` inside stable-baselines3, derives one from it: :func:`narrow_seed`)."""


def narrow_seed(seed: int, below: int, *salt: int) -> int:
    """``seed`` for a library that takes smaller seeds than the core (``np.random.seed`` inside
    stable-baselines3, scikit-learn's ``random_state``: [0, 2^32)): the seed itself below
    ``below``, so those runs keep their numbers; above it a 32-bit number derived from the seed
    and ``salt`` (``numpy.random.SeedSequence``), so that no two seeds share one by wrapping."""
    seed = int(seed)
    if 0 <= seed < below:
        return seed
    import numpy as np

    return int(np.random.SeedSequence([seed, *salt]).generate_state(1)[0])


@dataclass(frozen=True)
class Range:
    """The allowed values of a numeric field (or of every item of a tuple/list field).

    ``gt``/``ge`` are the exclusive/inclusive lower bounds, ``lt``/``le`` the upper ones (``None``:
    unbounded on that side). ``finite=False`` admits ``-inf``/``inf`` where a bound allows them
    (NaN is never admitted). ``min_items``/``max_items`` bound the length of a tuple or list.
    """

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    finite: bool = True
    min_items: int | None = None
    max_items: int | None = None

    def admits(self, value: Any) -> bool:
        """True if the number ``value`` lies in the range (not for tuples: see :meth:`check`)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if isinstance(value, float) and (math.isnan(value) or (self.finite and math.isinf(value))):
            return False
        if self.gt is not None and not value > self.gt:
            return False
        if self.ge is not None and not value >= self.ge:
            return False
        if self.lt is not None and not value < self.lt:
            return False
        if self.le is not None and not value <= self.le:
            return False
        return True

    def describe(self) -> str:
        """The range in interval notation, e.g. ``(0, 0.005]``, ``>= 1``, ``[0, 1], 1-8 items``."""
        low = f"({_num(self.gt)}" if self.gt is not None else (
            f"[{_num(self.ge)}" if self.ge is not None else None)
        high = f"{_num(self.lt)})" if self.lt is not None else (
            f"{_num(self.le)}]" if self.le is not None else None)
        if low and high:
            text = f"{low}, {high}"
        elif low:
            text = (">" if low.startswith("(") else ">=") + " " + low[1:]
        elif high:
            text = ("<" if high.endswith(")") else "<=") + " " + high[:-1]
        else:
            text = "any finite number" if self.finite else "any number"
        if self.min_items is not None or self.max_items is not None:
            lo_n = self.min_items if self.min_items is not None else 0
            hi_n = self.max_items if self.max_items is not None else "any"
            text += f", {lo_n}-{hi_n} items"
        return text

    def check(self, key: str, value: Any, plugin: str | None = None) -> None:
        """ConfigError naming ``key`` unless ``value`` (a number, a tuple/list of them, or None)
        lies in the range; its hint names ``plugin`` when given."""
        if value is None or isinstance(value, (bool, str)):
            return
        if isinstance(value, (tuple, list)):
            if self.min_items is not None and len(value) < self.min_items:
                raise ConfigError(f"config key {key!r} needs at least {self.min_items} value(s) "
                                  f"({self.describe()}), got {len(value)}")
            if self.max_items is not None and len(value) > self.max_items:
                raise ConfigError(f"config key {key!r} takes at most {self.max_items} value(s) "
                                  f"({self.describe()}), got {len(value)}")
            for item in value:
                self._check_number(key, item, plugin, "every value of ")
            return
        self._check_number(key, value, plugin)

    def _check_number(self, key: str, value: Any, plugin: str | None, which: str = "") -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return
        if not self.admits(value):
            bounds = dataclasses.replace(self, min_items=None, max_items=None).describe()
            raise ConfigError(f"{which}config key {key!r} must be in {bounds}, got {_num(value)}",
                              hint=keys_hint(plugin))


def keys_hint(plugin: str | None = None) -> str:
    """The hint of a domain error: the command that lists every key's range (``plugin`` filled in
    when known, else the placeholder ``<name>``)."""
    return f"`musician run --plugin {plugin or '<name>'} --keys` lists every key's range"


FINITE = Range()
"""The domain of a float field that declares none: any finite number."""


def _num(value: Any) -> str:
    if isinstance(value, float):
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return f"{value:g}"
    if isinstance(value, int) and abs(value) >= 10 ** 15:
        try:
            return f"{value:.3g}"
        except OverflowError:  # 10^309 or more: no float holds it
            return _big_int(value)
    return str(value)


def _big_int(value: int) -> str:
    """An integer too large for a float in three significant digits, as ``:.3g`` writes a float
    (``1e+309``, ``-1.23e+404``): from a :class:`~decimal.Decimal`, which holds it exactly and,
    unlike ``str``, writes one of any number of digits."""
    mantissa, _, exponent = format(Decimal(value), ".3g").partition("e")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{exponent}"


def _is_numeric(hint: Any) -> bool:
    """True for int/float hints and tuples/lists of them (bool excluded)."""
    if hint in (int, float):
        return True
    origin = get_origin(hint)
    if origin in (tuple, list):
        return any(_is_numeric(a) for a in get_args(hint) if a is not Ellipsis)
    if origin is not None and type(None) in get_args(hint):  # Optional[int]
        return any(_is_numeric(a) for a in get_args(hint) if a is not type(None))
    return False


def _has_float(hint: Any) -> bool:
    if hint is float:
        return True
    return any(_has_float(a) for a in get_args(hint) if a is not Ellipsis)


@dataclass(frozen=True)
class FieldDomain:
    """One numeric field of a config: its dotted key, type hint, default and domain."""

    key: str
    hint: Any
    default: Any
    domain: Range
    declared: bool
    """False when the field declares no :class:`Range` (then floats need only be finite)."""


def domain_fields(cls: type, prefix: str = "") -> list[FieldDomain]:
    """Every numeric field of config dataclass ``cls`` (nested dataclasses dotted)."""
    hints = get_type_hints(cls, include_extras=True)
    out: list[FieldDomain] = []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        ranges: list[Range] = []
        if get_origin(hint) is Annotated:
            ranges = [m for m in hint.__metadata__ if isinstance(m, Range)]
            hint = get_args(hint)[0]
        key = prefix + f.name
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out.extend(domain_fields(hint, key + "."))
            continue
        if not _is_numeric(hint):
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        out.append(FieldDomain(key, hint, default, ranges[0] if ranges else FINITE, bool(ranges)))
    return out


def check_domains(config: Any, cls: type | None = None, plugin: str | None = None) -> None:
    """ConfigError for the first numeric field of the config instance outside its domain (its
    hint names ``plugin`` when given)."""
    for fd in domain_fields(cls or type(config)):
        value: Any = config
        for part in fd.key.split("."):
            value = getattr(value, part)
        if fd.declared or _has_float(fd.hint):
            fd.domain.check(fd.key, value, plugin)


def check_seed(seed: Any, what: str = "--seed") -> int:
    """``seed`` if it is an integer in [0, 2^63); ConfigError otherwise."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        huge = isinstance(seed, int) and abs(seed) >= 10 ** 40  # its digits in full are no use
        shown = _num(seed) if huge else shorten(repr(seed))
        raise ConfigError(f"{what} must be an integer in [0, 2^63), got {shown}")
    return seed


SEED = Range(ge=0, lt=SEED_LIMIT)
"""The domain of a seed field."""

__all__ = ["Range", "FINITE", "SEED", "SEED_LIMIT", "FieldDomain", "domain_fields",
           "check_domains", "check_seed", "keys_hint"]
