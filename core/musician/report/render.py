"""The Jinja2 environment of the report templates (``templates/``, autoescaped)."""

from __future__ import annotations

import functools
import math
from typing import Any

from musician import audio_io


@functools.lru_cache(maxsize=1)
def environment():
    """The template environment: package templates, HTML autoescape, strict undefined names."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("musician.report", "templates"),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = format_value
    env.filters["csvnum"] = format_csv_number
    return env


def format_value(value: Any) -> str:
    """A metric or config value as a reader sees it: 4 significant digits for floats."""
    if value is None or value == "":
        return "–"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def format_csv_number(value: Any) -> str:
    """A number read from a CSV cell (a string) formatted as :func:`format_value` does; other
    text unchanged."""
    try:
        return format_value(float(value))
    except (TypeError, ValueError):
        return format_value(value)


def write_page(template: str, path, **context: Any):
    """Render ``template`` with ``context`` and write it to ``path`` atomically."""
    html = environment().get_template(template).render(**context)
    return audio_io.atomic_write_text(path, html)
