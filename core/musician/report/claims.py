"""The paper's claims about a metric, read from a plugin's ``claims.toml`` (experiments issue).

Read defensively: a plugin without ``claims.toml``, or with one this reader does not understand,
simply gets no claims column. A claim is a table with at least ``metric`` and ``test``; its figure
is ``paper_figure`` (or ``figure``, or ``where``). The file may hold ``[[claims]]`` (a list) or one
table per claim id. A threshold test (``"iou_at_70 >= 0.5"``) is checked against one run's value;
a comparison between learners (``"avpe > random"``) cannot be judged from one run.
"""

from __future__ import annotations

import importlib.util
import operator
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

CLAIMS_FILE = "claims.toml"
_THRESHOLD = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(>=|<=|==|>|<)\s*([-+]?[\d.]+(?:[eE][-+]?\d+)?)\s*$")
_OPERATORS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt,
              "==": operator.eq}


@dataclass(frozen=True)
class Claim:
    """One claim of the paper about one metric."""

    id: str
    metric: str
    figure: str
    test: str

    def judge(self, metrics: Mapping[str, Any]) -> str:
        """``"meets"``, ``"misses"``, or why it cannot be judged from one run."""
        match = _THRESHOLD.match(self.test)
        if not match:
            return "n/a: a comparison of learners (see the sweep)"
        name, op, threshold = match.group(1), match.group(2), float(match.group(3))
        value = metrics.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return "n/a: no value"
        return "meets" if _OPERATORS[op](float(value), threshold) else "misses"


def plugin_claims_file(module: str) -> Path | None:
    """``claims.toml`` beside the plugin's module (or one or two folders up), if any."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin:
        return None
    folder = Path(spec.origin).resolve().parent
    for candidate in (folder, folder.parent, folder.parent.parent):
        if (candidate / CLAIMS_FILE).is_file():
            return candidate / CLAIMS_FILE
    return None


def read_claims(path: Path | None) -> list[Claim]:
    """The claims of a ``claims.toml``; an empty list for no file or an unreadable one."""
    if path is None:
        return []
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    raw = data.get("claims", data)
    if isinstance(raw, Mapping):
        items = [dict(v, id=v.get("id", k)) for k, v in raw.items() if isinstance(v, Mapping)]
    elif isinstance(raw, list):
        items = [dict(v) for v in raw if isinstance(v, Mapping)]
    else:
        items = []
    claims = []
    for i, item in enumerate(items):
        metric, test = item.get("metric"), item.get("test")
        if not isinstance(metric, str) or not isinstance(test, str):
            continue
        figure = item.get("paper_figure") or item.get("figure") or item.get("where") or ""
        claims.append(Claim(str(item.get("id", f"claim{i + 1}")), metric, str(figure), test))
    return claims
