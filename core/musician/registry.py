"""Plugin discovery and registration: pluggy, fed only by the entry-point group ``musician``.

:class:`PluginRegistry` lists entry points without importing them, loads the ones asked for,
calls their :func:`~musician.hookspecs.register_components` hook with a :class:`Registrar` that
knows which plugin and distribution is registering, and keeps broken plugins (with the reason)
instead of failing.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.metadata as md
import keyword
import logging
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import pluggy

from musician import extras, hookspecs
from musician.config_defaults import check_config_defaults
from musician.errors import PluginError, with_article
from musician.load_failures import (CORE_DISTRIBUTION, distributions_without_plugins,
                                    load_failure, no_hook_error)
from musician.interfaces import (
    Actuator,
    Evaluator,
    Instrument,
    Learner,
    PerceptExtractor,
    PhysicsBackend,
)

log = logging.getLogger(__name__)

COMPONENT_KINDS: dict[str, type] = {
    "instrument": Instrument,
    "actuator": Actuator,
    "percept_extractor": PerceptExtractor,
    "learner": Learner,
    "evaluator": Evaluator,
}
"""Interface each component kind must implement."""

RUNNABLE_KINDS = ("config", *COMPONENT_KINDS)
"""What a plugin must register to be run with ``musician run``."""

BACKENDS_GROUP = "musician.backends"
"""Entry-point group declaring who provides a backend without importing anyone: each entry's
name is a backend name, its value the name of the plugin (``musician`` entry point) that
registers it, e.g. ``mujoco = "backends"``."""

DEFAULT_LONGEST_TARGET_S = 300.0
"""The longest target (seconds) of a plugin that declares none (``registrar.longest_target``)."""
MIDI_SUFFIXES = (".mid", ".midi", ".kar", ".smf")
"""Suffixes of MIDI files: not an audio target (``registrar.default_target(audio=...)``)."""
AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3", ".aif", ".aiff")
"""Suffixes of audio files: not a score (``registrar.default_target(score=...)``)."""
MIN_CPUS_PER_RUN = 0.01
"""The smallest ``cpus_per_run`` (Ray refuses requests finer than 0.0001 of a core)."""


@dataclass
class PluginInfo:
    """One plugin: where it came from, what it registered, and whether it works."""

    name: str
    distribution: str
    version: str
    module: str
    status: str = "not loaded"
    """``"ok"``, ``"broken"``, ``"needs"`` (an optional dependency is missing; ``reason`` says
    what to install) or ``"not loaded"``."""
    reason: str = ""
    hint: str = ""
    """What to do about :attr:`reason` (a broken plugin)."""
    error: BaseException | None = None
    """The exception that broke the plugin, with its traceback (what ``musician --debug``
    shows: :meth:`PluginRegistry.get` raises from it); ``None`` if none did."""
    components: dict[str, type] = field(default_factory=dict)
    config_class: type | None = None
    backend_name: str | None = None
    backends: dict[str, type] = field(default_factory=dict)
    default_target_audio: Path | None = None
    default_score: Path | None = None
    check_overrides: dict[str, Any] = field(default_factory=dict)
    longest_target_s: float = DEFAULT_LONGEST_TARGET_S
    """The longest target audio or score (seconds) the plugin accepts."""
    requires: tuple[str, ...] = ()
    """Modules the plugin needs at run time (``registrar.requires``)."""
    requirements_checked: bool = False
    learners: dict[str, type] = field(default_factory=dict)
    """Every registered learner by name, in registration order."""
    default_learner: str | None = None
    """The name of the learner ``musician run`` uses without ``--learner``."""
    learner_configs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Config settings a learner makes before the user's own (``registrar.learner(config=...)``),
    by learner name; learners without any are absent."""
    melody_metrics: bool = True
    """Whether the core adds its common melody metrics (``melody_note_accuracy`` ...: its
    transcriber's hearing of the performance against the reference melody) to the plugin's
    (``registrar.melody_metrics``)."""
    cpus_per_run: float | Callable[[Any, str], float] = 1.0
    """CPU cores one run of this plugin keeps busy (a sweep schedules its cells by it): a number,
    or a function of the run's resolved config and learner name (:meth:`cpus_for`)."""

    @property
    def runnable(self) -> bool:
        """True if it registered everything ``musician run`` needs."""
        return self.config_class is not None and all(k in self.components for k in COMPONENT_KINDS)

    def component(self, kind: str) -> type:
        """The class registered for ``kind``; PluginError if none."""
        if kind not in self.components:
            raise PluginError(f"plugin {self.name!r} registers no {kind}",
                              hint="see `musician plugins` for what each plugin provides")
        return self.components[kind]

    def cpus_for(self, config: Any, learner: str) -> float:
        """CPU cores a run of ``learner`` with the resolved ``config`` keeps busy
        (``registrar.cpus_per_run``); PluginError if the plugin's function gives no positive
        number."""
        cpus = self.cpus_per_run
        if callable(cpus):
            try:
                cpus = cpus(config, learner)
            except Exception as exc:
                raise PluginError(f"plugin {self.name!r}: its cpus_per_run function failed for "
                                  f"learner {learner!r}: {type(exc).__name__}: {exc}") from exc
            if not _positive_number(cpus, MIN_CPUS_PER_RUN):
                raise PluginError(f"plugin {self.name!r}: its cpus_per_run function gave "
                                  f"{cpus!r} for learner {learner!r}, not a positive number "
                                  f"(at least {MIN_CPUS_PER_RUN})")
        return float(cpus)

    def learner_name(self, name: str | None = None) -> str:
        """``name`` checked against the registered learners (``None``: the default learner);
        PluginError naming the valid ones otherwise."""
        if name is None or name == "":
            if self.default_learner is None:
                raise PluginError(f"plugin {self.name!r} registers no learner")
            return self.default_learner
        if name not in self.learners:
            valid = ", ".join(self.learners) or "none"
            raise PluginError(f"plugin {self.name!r} has no learner named {name!r}; its learners: "
                              f"{valid}", hint="see `musician plugins`")
        return name

    def learner_class(self, name: str | None = None) -> type:
        """The learner class registered as ``name`` (``None``: the default learner)."""
        return self.learners[self.learner_name(name)]

    def learner_config(self, name: str | None = None) -> dict[str, Any]:
        """The config settings learner ``name`` (``None``: the default learner) makes before the
        user's ``--config`` and ``--set``; empty for a learner without any, or a plugin without
        learners."""
        if not self.learners:
            return {}
        return dict(self.learner_configs.get(self.learner_name(name), {}))


class Registrar:
    """Handed to :func:`~musician.hookspecs.register_components`; checks each registration."""

    def __init__(self, info: PluginInfo, registry: "PluginRegistry") -> None:
        self._info = info
        self._registry = registry
        self._explicit_default: str | None = None
        self._called: set[str] = set()

    def _once(self, call: str) -> None:
        """PluginError on a second call of a registrar method a plugin makes once (a second
        ``config`` or ``uses_backend`` would silently replace the first)."""
        if call in self._called:
            raise PluginError(f"registrar.{call} was called twice",
                              hint=f"call registrar.{call} once")
        self._called.add(call)

    def _component(self, kind: str, cls: Any) -> None:
        self._check_component(kind, cls)
        if kind in self._info.components:
            raise PluginError(f"registered two {kind}s")
        self._info.components[kind] = cls

    def _check_component(self, kind: str, cls: Any) -> None:
        interface = COMPONENT_KINDS[kind]
        if not (isinstance(cls, type) and issubclass(cls, interface)):
            raise PluginError(
                f"registered {cls!r} as {kind}, which is not a subclass of "
                f"musician.{interface.__name__}")
        if getattr(cls, "__abstractmethods__", None):
            missing = ", ".join(sorted(cls.__abstractmethods__))
            raise PluginError(f"{kind} {cls.__name__} does not implement {missing}")

    def instrument(self, cls: type[Instrument]) -> None:
        """Register the plugin's :class:`~musician.interfaces.Instrument` class."""
        self._component("instrument", cls)

    def actuator(self, cls: type[Actuator]) -> None:
        """Register the plugin's :class:`~musician.interfaces.Actuator` class."""
        self._component("actuator", cls)

    def percept_extractor(self, cls: type[PerceptExtractor]) -> None:
        """Register the plugin's :class:`~musician.interfaces.PerceptExtractor` class."""
        self._component("percept_extractor", cls)

    def learner(self, cls: type[Learner], name: str | None = None,
                default: bool | None = None, config: Mapping[str, Any] | None = None) -> None:
        """Register a :class:`~musician.interfaces.Learner` class under ``name``.

        A plugin may register several learners (its method and honest baselines); one is the
        default, which ``musician run`` uses without ``--learner``: the one registered with
        ``default=True``, else the first registered. A single unnamed learner is named
        ``"default"``.

        ``config`` holds config settings (keys as for ``--set``) that this learner makes on top of
        the config's defaults, e.g. a paper's published hyperparameters: the same class may be
        registered under several names with different settings. They apply before the user's
        ``--config`` and ``--set``, which may change them, and they show in the run's
        ``config.json`` and in ``musician run --keys --learner NAME``.
        """
        self._check_component("learner", cls)
        info = self._info
        name = "default" if name is None else name
        _check_name(name, "learner", info.name)
        if name in info.learners:
            raise PluginError(f"registered two learners named {name!r}",
                              hint="give each learner its own name=")
        if default and self._explicit_default is not None:
            raise PluginError(f"registered two default learners: "
                              f"{self._explicit_default!r} and {name!r}")
        if config is not None:
            if not isinstance(config, Mapping) or not all(isinstance(k, str) for k in config):
                raise PluginError(f"learner {name!r}: config must be a mapping of config keys "
                                  f"to values, got {config!r}")
            if config:
                info.learner_configs[name] = dict(config)
        info.learners[name] = cls
        if default:
            self._explicit_default = name
        if default or info.default_learner is None:
            info.default_learner = name
            info.components["learner"] = cls

    def cpus_per_run(self, cpus: float | Callable[[Any, str], float]) -> None:
        """CPU cores one run keeps busy (default 1); a sweep gives each cell this many. A number,
        or a function ``cpus(config, learner) -> float`` of the run's resolved config and
        learner name, for runs whose processes a setting chooses (e.g. ``lambda config,
        learner: config.n_envs``)."""
        self._once("cpus_per_run")
        if callable(cpus):
            self._info.cpus_per_run = cpus
            return
        if not _positive_number(cpus, MIN_CPUS_PER_RUN):
            raise PluginError(f"cpus_per_run must be a positive number (at least "
                              f"{MIN_CPUS_PER_RUN}) or a function of (config, learner), got {cpus!r}")
        self._info.cpus_per_run = float(cpus)

    def melody_metrics(self, enabled: bool) -> None:
        """Whether a run's metrics include the core's common melody metrics (default True):
        ``melody_note_accuracy``, ``melody_onset_time_diff_ms``, ``melody_dynamics_spearman`` and
        the rest, the core's transcriber (pitch tracking) hearing the performance against the
        reference melody, added whenever the reference has pitched notes. An unpitched
        instrument (a drum), whose pitch the transcriber cannot hear, turns them off."""
        self._once("melody_metrics")
        if not isinstance(enabled, bool):
            raise PluginError(f"melody_metrics takes True or False, got {enabled!r}")
        self._info.melody_metrics = enabled

    def evaluator(self, cls: type[Evaluator]) -> None:
        """Register the plugin's :class:`~musician.interfaces.Evaluator` class."""
        self._component("evaluator", cls)

    def config(self, cls: type) -> None:
        """Register the plugin's configuration dataclass (every field with a default)."""
        self._once("config")
        if not dataclasses.is_dataclass(cls) or not isinstance(cls, type):
            raise PluginError(f"config {cls!r} is not a dataclass")
        for f in dataclasses.fields(cls):
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise PluginError(f"config field {f.name!r} has no default (defaults are the "
                                  "paper's parameters)",
                                  hint=f"give {cls.__name__}.{f.name} a default value")
        self._info.config_class = cls

    def uses_backend(self, name: str) -> None:
        """Name the physics backend the plugin runs on (one some installed plugin registers;
        else ``musician plugins`` shows the plugin broken, naming the known backends)."""
        self._once("uses_backend")
        _check_name(name, "backend", self._info.name)
        self._info.backend_name = name

    def backend(self, name: str, cls: type[PhysicsBackend]) -> None:
        """Register a physics backend under a global ``name``."""
        _check_name(name, "backend", self._info.name)
        if not (isinstance(cls, type) and issubclass(cls, PhysicsBackend)):
            raise PluginError(f"backend {cls!r} is not a subclass of musician.PhysicsBackend")
        if getattr(cls, "__abstractmethods__", None):
            missing = ", ".join(sorted(cls.__abstractmethods__))
            raise PluginError(f"backend {cls.__name__} does not implement {missing}")
        owner = self._registry.backend_owner(name)
        if owner is not None and owner.name != self._info.name:
            self._registry.backend_clashes.setdefault(name, []).extend(
                f"plugin {p.name!r} of distribution {p.distribution!r}" for p in (owner, self._info)
                if f"plugin {p.name!r} of distribution {p.distribution!r}"
                not in self._registry.backend_clashes.get(name, []))
            raise PluginError(
                f"backend name {name!r} is registered twice: by plugin {owner.name!r} of "
                f"distribution {owner.distribution!r} and by plugin {self._info.name!r} of "
                f"distribution {self._info.distribution!r}")
        self._info.backends[name] = cls

    def default_target(self, audio: str | Path | None = None, score: str | Path | None = None) -> None:
        """Files ``musician run`` uses when ``--target``/``--score`` are not given: absolute
        paths (e.g. ``Path(__file__).parent / "data" / "take.wav"``; a relative one would be
        found only from the plugin's own folder), the audio not a MIDI file, the score not an
        audio file (:func:`_default_file`)."""
        self._once("default_target")
        self._info.default_target_audio = _default_file(audio, "audio", midi=False)
        self._info.default_score = _default_file(score, "score", midi=True)

    def requires(self, *modules: str) -> None:
        """Name modules the plugin imports lazily at run time (e.g. ``"torch"``); if one is not
        installed, ``musician plugins`` shows the plugin as needing the extra that provides it
        (:mod:`musician.extras`) instead of failing at run time."""
        for module in modules:
            if not isinstance(module, str) or not all(p.isidentifier() for p in module.split(".")):
                raise PluginError(f"requires({module!r}): not a module name")
        self._info.requires += tuple(modules)

    def check_overrides(self, overrides: Mapping[str, Any]) -> None:
        """Config overrides that make a run small enough for the conformance kit (checked against
        the config when registration ends)."""
        self._once("check_overrides")
        if not isinstance(overrides, Mapping) or not all(isinstance(k, str) for k in overrides):
            raise PluginError(f"check_overrides must be a mapping of config keys to values, "
                              f"got {overrides!r}")
        self._info.check_overrides = dict(overrides)

    def longest_target(self, seconds: float) -> None:
        """The longest target audio or score (seconds) the plugin accepts; a longer one is
        refused before any work (and before the audio is decoded), and ``musician render``
        renders no longer score (its end plus the tail)."""
        self._once("longest_target")
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) \
                or not 0 < seconds < 1e6:
            raise PluginError(f"longest_target {seconds!r} is not a "
                              "positive number of seconds")
        self._info.longest_target_s = float(seconds)

    def finish(self) -> None:
        """Called once every hook has registered: the config's bare defaults must build, each of
        its field's type and in its range (:func:`check_config_defaults`: a bad default is the
        default's fault, not that of the settings below), then the check overrides and each
        learner's config settings must be valid config."""
        from musician.config import build_config
        from musician.errors import ConfigError

        cls = self._info.config_class
        if cls is None:
            return
        check_config_defaults(cls)
        checked = [("check_overrides", "check_overrides", self._info.check_overrides)]
        checked += [(f"learner {name!r}'s config", "a learner's config", settings)
                     for name, settings in self._info.learner_configs.items()]
        for what, kind, settings in checked:
            try:
                build_config(cls, settings)
            except ConfigError as exc:
                raise PluginError(f"{what}: {exc.message}",
                                  hint=f"{kind} takes keys of the registered config") from None
        if callable(self._info.cpus_per_run):  # a slip shows here, not first in a sweep's cells
            for name in self._info.learners:
                self._info.cpus_for(build_config(cls, self._info.learner_configs.get(name, {})), name)


def _default_file(path: Any, what: str, midi: bool) -> Path | None:
    """``registrar.default_target``'s ``path`` checked: ``None``, or an absolute path, for a
    score (``midi``) not an audio file's name, for audio not a MIDI file's; PluginError naming
    what is wrong otherwise. A file missing from the installation is not checked here: only a run
    that uses the default (no ``--target``/``--score``) needs it, and says so then."""
    if path is None:
        return None
    if not isinstance(path, (str, os.PathLike)):
        raise PluginError(f"default_target({what}={path!r}): not a path")
    file = Path(path)
    if not file.is_absolute():
        raise PluginError(f"default_target({what}={str(file)!r}) is a relative path, found only "
                          "from the plugin's own folder",
                          hint='give Path(__file__).parent / "data" / ... (an absolute path)')
    suffix = file.suffix.lower()
    if midi and suffix in AUDIO_SUFFIXES:
        raise PluginError(f"default_target(score={str(file)!r}) is an audio file; a score is a "
                          "MIDI file", hint="give it as audio=")
    if not midi and suffix in MIDI_SUFFIXES:
        raise PluginError(f"default_target(audio={str(file)!r}) is a MIDI file, not audio",
                          hint="give it as score=")
    return file


def _positive_number(value: Any, least: float = 0.0) -> bool:
    """True for a finite real number above 0 and at least ``least`` (numpy's too; not a bool)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and 0 < value < float("inf") and value >= least)


def _check_name(name: Any, what: str, plugin: str) -> None:
    if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
        raise PluginError(f"{what} name {name!r} is not a valid identifier")


class PluginRegistry:
    """The installed plugins, found through entry points and loaded on demand."""

    def __init__(self, entry_points: Iterable[md.EntryPoint] | None = None) -> None:
        self.pm = pluggy.PluginManager(hookspecs.PROJECT_NAME)
        self.pm.add_hookspecs(hookspecs)
        self.plugins: dict[str, PluginInfo] = {}
        self._entry_points: dict[str, md.EntryPoint] = {}
        self._installed = entry_points is None
        self.duplicates: list[str] = []
        self.backend_clashes: dict[str, list[str]] = {}
        """Backend name -> the plugins (with distributions) that registered it, when two did."""
        eps = list(entry_points if entry_points is not None
                   else md.entry_points(group=hookspecs.PROJECT_NAME))
        self.backend_declarations = _backend_declarations(eps, entry_points is None)
        """Backend name -> names of the plugins whose distribution declares they provide it."""
        for ep in sorted(eps, key=lambda e: e.name):
            dist = getattr(ep, "dist", None)
            dist_name = dist.metadata["Name"] if dist is not None else "?"
            version = dist.version if dist is not None else "?"
            if ep.name in self.plugins:
                _mark_clash(self.plugins[ep.name], dist_name)
                self.duplicates.append(ep.name)
                continue
            self.plugins[ep.name] = PluginInfo(ep.name, dist_name, version, ep.value)
            self._entry_points[ep.name] = ep

    # -- loading -----------------------------------------------------------------------------

    def load(self, name: str) -> PluginInfo:
        """Import and register one plugin (once). Broken plugins are marked, not raised: the
        reason says what broke, where the plugin's own code raised, and (``hint``) what to do."""
        info = self.plugins.get(name)
        if info is None:
            raise self.unknown_plugin(name)
        if info.status != "not loaded":
            return info
        ep = self._entry_points[name]
        imported = False
        try:
            module = ep.load()
            imported = True
            self._register(ep, module, info)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # import or registration failed (even sys.exit): report
            info.status, info.reason, info.hint = load_failure(exc, ep, info.distribution, imported)
            info.error = exc
        else:
            info.status = "ok"
        if info.status in ("broken", "needs"):
            log.debug("plugin %s is %s: %s", name, info.status, info.reason)
            _forget_registrations(info)
            if self.pm.is_registered(self.pm.get_plugin(name)):
                self.pm.unregister(name=name)
        return info

    def _register(self, ep: md.EntryPoint, module: Any, info: PluginInfo) -> None:
        """Register the entry point's loaded ``module`` with pluggy and call its
        register_components hook; PluginError when it has none, or it called no registrar
        method (registered nothing)."""
        self.pm.register(module, name=ep.name)
        self.pm.check_pending()
        impls = [i for i in self.pm.hook.register_components.get_hookimpls()
                 if i.plugin_name == ep.name]
        if not impls:
            raise no_hook_error(ep, module, info.distribution)
        registrar = Registrar(info, self)
        untouched = PluginInfo(info.name, info.distribution, info.version, info.module)
        returned = [impl.function(registrar=registrar) for impl in impls]
        if info == untouched:  # no registrar method was called
            said = [with_article(type(r).__name__) for r in returned if r is not None]
            raise PluginError(
                "register_components registered nothing"
                + (f" (it returned {said[0]}, which is ignored)" if said else ""),
                hint="call the registrar's methods in it (registrar.config(Config), "
                     "registrar.instrument(Instrument), ...)")
        registrar.finish()

    def load_all(self) -> list[PluginInfo]:
        """Load every installed plugin; returns them sorted by name."""
        for name in list(self.plugins):
            self.load(name)
        for info in list(self.plugins.values()):
            self.check_requirements(info)
        return [self.plugins[n] for n in sorted(self.plugins)]

    def check_requirements(self, info: PluginInfo) -> None:
        """Mark a loaded plugin ``"broken"`` if no installed plugin provides the backend it uses
        (``registrar.uses_backend``: a misspelt name shows in ``musician plugins``, not only when
        it runs) or its provider is broken, ``"needs"`` if a module it requires, or its backend
        requires (:attr:`PhysicsBackend.requires`), is not installed."""
        if info.status != "ok" or info.requirements_checked:
            return
        info.requirements_checked = True
        modules = list(info.requires)
        if info.backend_name:
            try:
                modules += list(getattr(self.backend_class(info.backend_name), "requires", ()))
            except PluginError as exc:
                info.status, info.reason, info.hint = "broken", exc.message, exc.hint or ""
                _forget_registrations(info)
                return
        missing = extras.missing_modules(modules)
        if missing:
            info.status, info.reason = "needs", extras.needs_message(missing)

    def get(self, name: str) -> PluginInfo:
        """A loaded, working plugin; PluginError if unknown or broken (raised from the exception
        that broke it, so that ``musician --debug`` shows that one's traceback)."""
        info = self.load(name)
        self.check_requirements(info)
        if info.status == "needs":
            raise PluginError(f"plugin {name!r} {info.reason}",
                              hint="install that optional dependency group, then check "
                                   "`musician plugins`") from info.error
        if info.status != "ok":
            raise PluginError(f"plugin {name!r} is broken: {info.reason}",
                              hint=info.hint or "reinstall it or see `musician plugins`") from info.error
        return info

    def unknown_message(self, name: str) -> str:
        """One line naming the installed plugins."""
        installed = ", ".join(sorted(self.plugins)) or "none"
        return f"no plugin named {name!r}; installed plugins: {installed}"

    def unknown_plugin(self, name: str) -> PluginError:
        """The error for a plugin name no installed entry point declares, the same from every
        command (raise it): the installed plugins, the closest name if one is close, an
        installed distribution that requires musician but declares no entry point in the group
        ``musician`` (a misspelt group), and where plugins come from."""
        message = self.unknown_message(name)
        near = difflib.get_close_matches(name, sorted(self.plugins), n=1)
        if near:
            message += f"; did you mean {near[0]!r}?"
        if self._installed:
            message += "".join(f"; {text}" for text in distributions_without_plugins())
        return PluginError(message, hint="plugins are found through the entry-point group "
                                         "`musician` of installed distributions: pip install the "
                                         "plugin, with its name under [project.entry-points.musician] "
                                         "in its pyproject.toml")

    # -- backends ----------------------------------------------------------------------------

    def backend_owner(self, name: str) -> PluginInfo | None:
        """The loaded plugin that registered backend ``name``, if any."""
        for info in self.plugins.values():
            if name in info.backends:
                return info
        return None

    def backend_provider(self, name: str) -> PluginInfo:
        """The plugin (with its distribution) that supplies backend ``name``; see
        :meth:`backend_class`."""
        self.backend_class(name)
        owner = self.backend_owner(name)
        assert owner is not None
        return owner

    def backend_class(self, name: str) -> type[PhysicsBackend]:
        """The backend class named ``name``.

        Loads only the plugins that declare it (entry-point group ``musician.backends``); if no
        installed distribution declares it, every plugin (each load is isolated). Two plugins
        registering the name is a PluginError naming both distributions; a declared provider
        that does not load is one naming it and why. A backend registered by a plugin already
        loaded (the one asked for) and declared by none needs no search."""
        declared = [p for p in self.backend_declarations.get(name, ()) if p in self.plugins]
        searched = declared
        if not declared and self.backend_owner(name) is None:
            searched = list(self.plugins)  # fallback: nobody declares it, look everywhere
        for other in searched:
            if self.plugins[other].status == "not loaded":
                self.load(other)
        if name in self.backend_clashes:
            raise PluginError(f"backend name {name!r} is registered by "
                              f"{' and by '.join(self.backend_clashes[name])}",
                              hint="uninstall one of them")
        owner = self.backend_owner(name)
        if owner is None:
            raise self._no_backend(name, declared)
        return owner.backends[name]

    def _no_backend(self, name: str, declared: list[str]) -> PluginError:
        """The error for backend ``name`` that no loaded plugin registers: its declared
        provider's failure when there is one, else the known backends."""
        for provider in (self.plugins[p] for p in declared):
            if provider.status in ("broken", "needs"):
                said = f"is broken: {provider.reason}" if provider.status == "broken" else provider.reason
                return PluginError(f"backend {name!r} comes from plugin {provider.name!r}, which {said}",
                                   hint=provider.hint or "see `musician plugins`")
        known = sorted(n for i in self.plugins.values() for n in i.backends)
        return PluginError(f"no physics backend named {name!r}; known backends: "
                           f"{', '.join(known) or 'none'}",
                           hint="install the plugin that provides it (e.g. musician's backends)")


def _mark_clash(first: PluginInfo, other: str) -> None:
    """Mark ``first`` broken: distribution ``other`` declares a plugin of the same name."""
    first.status = "broken"
    first.reason = (f"plugin name {first.name!r} is registered twice: by distribution "
                    f"{first.distribution!r} and by distribution {other!r}")
    newcomer = first.distribution if other == CORE_DISTRIBUTION else other
    first.hint = f"uninstall one of them or rename the entry point in {newcomer}"


def _forget_registrations(info: PluginInfo) -> None:
    """Drop what a plugin that turned out broken had registered (``musician plugins`` must not
    list it as provided)."""
    info.components.clear()
    info.backends.clear()
    info.learners.clear()
    info.learner_configs.clear()
    info.default_learner = None
    info.config_class = None
    info.backend_name = None


def _backend_declarations(eps: list[md.EntryPoint], installed: bool) -> dict[str, list[str]]:
    """Backend name -> plugin names, from ``musician.backends`` entry points: those installed,
    or (for a given list of plugin entry points) those of the same distributions."""
    if installed:
        declarations = list(md.entry_points(group=BACKENDS_GROUP))
    else:
        seen, declarations = set(), []
        for ep in eps:
            dist = getattr(ep, "dist", None)
            if dist is None or dist.metadata["Name"] in seen:
                continue
            seen.add(dist.metadata["Name"])
            declarations += [e for e in dist.entry_points if e.group == BACKENDS_GROUP]
    out: dict[str, list[str]] = {}
    for ep in declarations:
        plugin = ep.value.strip()
        if plugin not in out.setdefault(ep.name, []):
            out[ep.name].append(plugin)
    return out
