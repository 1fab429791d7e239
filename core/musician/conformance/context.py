"""What the checks of one plugin share: the plugin, its check config, one cached pipeline run, and
the outcome of each check (a check that needs another one that failed is not run).

When the pipeline fails, the check that guards the cause reports it in full, once; every other
check that needs the pipeline says ``not run: <cause>`` in a few words (:class:`NotRun`).
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from musician.errors import MusicianError, TruthAccessError
from musician.registry import PluginInfo, PluginRegistry

CORE_DIR = str(Path(__file__).resolve().parents[1])
"""Files under here are the core's; a failure is located at the last frame outside them."""


class CheckSkipped(Exception):
    """Raised by a check that does not apply to the plugin."""


class NotRun(Exception):
    """Raised by a check that cannot run because something it needs failed (named in the
    message)."""


def describe(exc: BaseException) -> str:
    """The whole message of ``exc``, on one line, with its hint, and for an unexpected exception
    its type and the plugin line that raised it."""
    if isinstance(exc, MusicianError):
        text = exc.message + (f" (hint: {exc.hint})" if exc.hint else "")
    else:
        text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, AssertionError) and "\nassert " in text:
        text = text.split("\nassert ", 1)[0]  # pytest's assertion rewriting adds the expression
    if not isinstance(exc, (AssertionError, MusicianError, CheckSkipped, NotRun)):
        text = f"{type(exc).__name__}: {text}"
        where = location(exc)
        if where:
            text += f" (at {where})"
    return " ".join(text.split())


def location(exc: BaseException) -> str:
    """``function (file:line)`` of the last traceback frame outside the core and the standard
    and third-party libraries (the plugin's own code), else of the last frame."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    own = [f for f in frames if not f.filename.startswith(CORE_DIR)
           and "site-packages" not in f.filename and "/lib/python" not in f.filename]
    frame = (own or frames)[-1]
    return f"{frame.name} ({frame.filename.rsplit('/', 1)[-1]}:{frame.lineno})"


@dataclass
class PipelineFailure:
    """Why a pipeline run failed, and which check reports it in full."""

    error: BaseException
    root_check: str

    @property
    def summary(self) -> str:
        """The cause in a few words, for the checks that could not run."""
        what = type(self.error).__name__
        where = location(self.error)
        return (f"the pipeline failed ({what}{' in ' + where if where else ''}); the cause is "
                f"reported by {self.root_check}")


def root_check_of(error: BaseException) -> str:
    """The check that guards a pipeline failure's cause."""
    if isinstance(error, TruthAccessError):
        return "learner_cannot_read_ground_truth"
    return "pipeline_runs"


@dataclass
class CheckContext:
    """What checks share: the plugin, and the (cached) results of small pipeline runs."""

    registry: PluginRegistry
    info: PluginInfo
    workdir: Path
    _runs: dict[Any, Any] = field(default_factory=dict)
    _failures: dict[Any, PipelineFailure] = field(default_factory=dict)
    outcomes: dict[str, Any] = field(default_factory=dict)
    """Results of the checks run so far, by name (see :func:`musician.conformance.run_check`)."""
    cache: dict[str, Any] = field(default_factory=dict)
    """Values several checks share (probe takes, a saved model)."""

    def config(self, learner: str | None = None) -> Any:
        """The plugin's config with learner ``learner``'s settings (``None``: the default
        learner's) and its check overrides (small and fast)."""
        from musician.runner import resolve_config

        return resolve_config(self.info, self.info.check_overrides, learner=learner)

    def component(self, kind: str) -> Any:
        """A fresh ``kind`` component (``instrument``, ``actuator``, ...) built from the check
        config, without the pipeline."""
        return self.info.component(kind)(self.config())

    def pipeline(self, index: int = 0, learner: str | None = None) -> Any:
        """A pipeline run with seed 0 on the check config (run ``index`` is a fresh repeat) with
        learner ``learner`` (``None``: the plugin's default learner).

        If the run fails, :class:`NotRun` naming the cause in a few words; the check that guards
        the cause reads it in full from :meth:`pipeline_failure`."""
        name = self.info.learner_name(learner)
        key: Any = index if name == self.info.default_learner else (index, name)
        if key in self._failures:
            raise NotRun(self._failures[key].summary)
        if key not in self._runs:
            from musician.runner import run_pipeline

            workdir = self.workdir / (f"run{index}" if key == index else f"run{index}-{name}")
            workdir.mkdir(parents=True, exist_ok=True)
            try:
                self._runs[key] = run_pipeline(self.registry, self.info, self.config(name), seed=0,
                                               workdir=workdir / "experience", learner=name)
            except Exception as exc:
                self._failures[key] = PipelineFailure(exc, root_check_of(exc))
                raise NotRun(self._failures[key].summary) from None
        return self._runs[key]

    def pipeline_failure(self, index: int = 0, learner: str | None = None) -> PipelineFailure | None:
        """The failure of run ``index`` (running it if it has not run yet), or None."""
        try:
            self.pipeline(index, learner)
        except NotRun:
            pass
        name = self.info.learner_name(learner)
        return self._failures.get(index if name == self.info.default_learner else (index, name))

    def shared(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()``, computed once per context under ``key``."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def close(self) -> None:
        """Close every component the runs built."""
        for result in self._runs.values():
            result.components.close()
