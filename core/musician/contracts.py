"""What the core checks of the values a plugin's components hand it, before it uses them.

A component that returns what its interface does not allow is a bug in the plugin. Found where
the core receives the value, it is named there, ``Class.method returned ...``
(:class:`~musician.errors.PluginContractError`, exit code 1), not where the value breaks
something later in another component or in the core. ``musician check`` runs the same
interfaces through the conformance kit.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Mapping, Sequence

import numpy as np

from musician.errors import PluginContractError, with_article
from musician.types import Audio, flatten_metrics

log = logging.getLogger(__name__)

METRIC_TYPES = (bool, int, float, str, type(None))
"""What a metric's value may be: a number, a bool, a string or None (undefined)."""


def _method(component: Any, method: str) -> str:
    return f"{type(component).__name__}.{method}"


def _kind(value: Any) -> str:
    return type(value).__name__


def checked_plan(plan: Any, learner: Any) -> Any:
    """``plan`` itself (the same object: a learner's ``perform`` may tell its own plan by
    identity), once it is what :meth:`Learner.plan` promises: a sequence of ``(start_s,
    command)`` pairs whose start is a finite number of seconds."""
    where = _method(learner, "plan")
    hint = "plan() returns a list of (start_s, command) pairs"
    if isinstance(plan, (str, bytes, Mapping)) or not isinstance(plan, Sequence):
        raise PluginContractError(f"{where} returned {with_article(_kind(plan))}, not a list "
                                  "of (start_s, command) pairs", hint=hint)
    for index, item in enumerate(plan):
        if isinstance(item, (str, bytes)) or not isinstance(item, Sequence):
            raise PluginContractError(f"{where} returned entry {index} as "
                                      f"{with_article(_kind(item))}, not a (start_s, command) "
                                      "pair", hint=hint)
        if len(item) != 2:
            raise PluginContractError(f"{where} returned entry {index} with {len(item)} items, "
                                      "not a (start_s, command) pair", hint=hint)
        start = item[0].item() if isinstance(item[0], np.ndarray) and item[0].ndim == 0 else item[0]
        if isinstance(start, bool) or not isinstance(start, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(start)):
            raise PluginContractError(f"{where} returned entry {index} starting at {start!r}, "
                                      "not a finite number of seconds", hint=hint)
    return plan  # the learner's own object: its perform() may recognise it


def checked_audio(audio: Any, instrument: Any) -> Audio:
    """``audio`` as :meth:`Instrument.sound` promises it: a :class:`~musician.types.Audio`."""
    if not isinstance(audio, Audio):
        raise PluginContractError(f"{_method(instrument, 'sound')} returned "
                                  f"{with_article(_kind(audio))}, not a musician.Audio",
                                  hint="sound() returns musician.Audio(samples, sample_rate)")
    return audio


def checked_metrics(metrics: Any, evaluator: Any,
                    specs: Mapping[str, Any]) -> dict[str, bool | int | float | str | None]:
    """``metrics`` as :meth:`Evaluator.evaluate` promises them: a mapping of metric names to
    numbers, bools, strings or None, numpy scalars made plain. A value that is not a finite
    number (NaN, inf) becomes None, the undefined metric, with one warning (JSON has no NaN). A
    metric that ``specs`` (the evaluator's ``metric_specs``) does not describe is kept, with one
    warning."""
    where = _method(evaluator, "evaluate")
    if not isinstance(metrics, Mapping):
        raise PluginContractError(f"{where} returned {with_article(_kind(metrics))}, not a dict "
                                  "of metrics",
                                  hint="evaluate() returns {metric name: value}")
    flat: dict[str, Any] = {}
    undefined = []
    for key, value in flatten_metrics(metrics).items():  # numpy scalars made plain
        if not isinstance(value, METRIC_TYPES):
            raise PluginContractError(
                f"{where} returned metric {key!r} as {with_article(_kind(value))}, not a number",
                hint="a metric is a number, a bool, a string or None; give arrays to plot() or "
                     "the learner's report")
        if isinstance(value, float) and not math.isfinite(value):
            undefined.append(f"{key} ({value})")
            value = None
        flat[key] = value
    if undefined:
        log.warning("%s returned %s: recorded as null (undefined); return None for a metric that "
                    "cannot be measured", where, ", ".join(undefined))
    unknown = [key for key in flat if key not in specs]
    if unknown:
        log.warning("%s returned metric(s) %s that its metric_specs does not describe",
                    where, ", ".join(unknown))
    return flat
