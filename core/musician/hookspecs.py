"""The hook specifications of musician: the reference for plugin authors.

A plugin is a Python module exposed through the entry-point group ``musician``; the entry-point
name is the plugin's name::

    # pyproject.toml of your distribution
    [project.entry-points.musician]
    drum_pad = "musician_drum_pad.plugin"

The module implements hooks with :data:`musician.hookimpl`. There is one hook,
:func:`register_components`; everything a plugin offers goes through the registrar it receives,
which checks each component's type and name as it arrives and records which distribution sent it::

    import musician

    @musician.hookimpl
    def register_components(registrar):
        registrar.config(DrumPadConfig)           # a dataclass; every field has a default
        registrar.instrument(DrumPad)             # musician.Instrument subclass
        registrar.actuator(OneJointFinger)        # musician.Actuator subclass
        registrar.percept_extractor(DrumOnsets)   # musician.PerceptExtractor subclass
        registrar.learner(TinyLearner, name="tiny", default=True)   # musician.Learner subclass
        registrar.learner(RandomHits, name="random")  # more learners: baselines (--learner)
        registrar.evaluator(DrumEvaluator)        # musician.Evaluator subclass
        registrar.uses_backend("mujoco")          # a backend some plugin registers
        registrar.default_target(audio=path_to_wav, score=path_to_mid)   # optional
        registrar.check_overrides({"babbling_s": 5.0})   # small config for the conformance kit
        registrar.longest_target(60.0)            # seconds of target audio or score it accepts
        registrar.requires("torch")               # optional: modules imported at run time
        registrar.cpus_per_run(1)                 # optional: cores one run keeps busy (sweeps)

A plugin may also register physics backends (``registrar.backend("name", BackendClass)``), as the
built-in ``backends`` plugin does. Declare each one in the entry-point group ``musician.backends``
(backend name = plugin name), so that ``musician run`` finds its provider without importing
every installed plugin; two plugins registering one backend name is an error naming both::

    [project.entry-points."musician.backends"]
    mujoco = "backends"

Keep the module light: import heavy libraries (torch, engines)
inside functions, so that ``musician plugins`` stays fast.

Construction: the runner builds ``Instrument(config)``, ``Actuator(config)``,
``PerceptExtractor(config)``, ``Learner(config, instrument, actuator, extractor)``,
``Evaluator(config, instrument)`` and ``Backend()``, with the resolved config dataclass.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from musician.registry import Registrar

PROJECT_NAME = "musician"
"""The pluggy project name and the entry-point group."""

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def register_components(registrar: "Registrar") -> None:
    """Register this plugin's components with ``registrar``.

    Called once per plugin, right after it is loaded. Use the registrar's methods:

    ``registrar.config(cls)``
        The plugin's configuration: a dataclass whose fields all have defaults (for a plugin
        that reproduces a publication, its parameters) and type hints of ``bool``, ``int``, ``float``, ``str``, ``tuple[...]``,
        ``list[...]``, ``Optional[...]``, ``Literal[...]`` or nested dataclasses (keys ``a.b``).
        Give every numeric field its domain, ``Annotated[float, Range(gt=0, le=...)]`` (see
        :mod:`musician.domains`): the builder refuses a value outside it in one line, and a float
        without one must at least be finite. A ``__post_init__`` may raise
        :class:`musician.ConfigError` for what one field's range cannot say.
    ``registrar.instrument(cls)``, ``registrar.actuator(cls)``,
    ``registrar.percept_extractor(cls)``, ``registrar.learner(cls)``, ``registrar.evaluator(cls)``
        Subclasses of the interfaces in :mod:`musician.interfaces`.
    ``registrar.learner(cls, name="default", default=None, config=None)``
        May be called several times, each learner with its own ``name`` (the plugin's method and
        its baselines); ``default=True`` marks the one ``musician run`` uses without
        ``--learner`` (else the first registered). ``config`` is a dict of config settings (keys
        as for ``--set``) the learner makes on top of the config's defaults, e.g. a paper's
        hyperparameters, so that one class serves under several names; the user's ``--config``
        and ``--set`` apply after them, and ``config.json`` records them.
    ``registrar.cpus_per_run(n)``
        CPU cores one run keeps busy (default 1): ``musician sweep`` schedules cells by it. ``n``
        is a number, or a function ``n(config, learner) -> float`` of the run's resolved config
        and learner name when a setting chooses how many processes a run starts (e.g.
        ``lambda config, learner: config.n_envs``). The embedded Ray gives a cell at most its
        ``--workers`` cores.
    ``registrar.melody_metrics(enabled)``
        Whether runs get the core's common melody metrics (default True): its transcriber hears
        the performance against the reference melody (``melody_note_accuracy``,
        ``melody_onset_time_diff_ms``, ``melody_dynamics_spearman``, ...). ``False`` for an
        unpitched instrument, whose pitch a pitch tracker cannot hear.
    ``registrar.uses_backend(name)``
        The physics backend the plugin runs on (a name some plugin registers).
    ``registrar.backend(name, cls)``
        A :class:`musician.PhysicsBackend` subclass under a global name.
    ``registrar.default_target(audio=None, score=None)``
        What ``musician run`` hears and scores when ``--target``/``--score`` are not given:
        absolute paths (e.g. ``Path(__file__).parent / "data" / "take.wav"``; a relative one
        would be found only from the plugin's folder), audio not a MIDI file, a score not an
        audio file.
    ``registrar.longest_target(seconds)``
        The longest target audio or score the plugin accepts (default 300 s). A longer file is
        refused from its header, before it is decoded; ``musician render`` refuses a score
        whose end plus ``--tail`` is longer.
    ``registrar.check_overrides(mapping)``
        Config overrides that make a run small enough for the conformance kit (seconds, not
        minutes).
    ``registrar.requires(*modules)``
        Modules the plugin imports at run time (inside functions). If one is missing,
        ``musician plugins`` lists the plugin as "needs `pip install musician[EXTRA]`"
        (:mod:`musician.extras`) instead of it failing during a run.

    Each call is checked at once; a wrong type or name raises :class:`musician.PluginError`,
    which marks the plugin broken with that reason. ``learner``, ``backend`` and ``requires``
    may be called several times; every other call once (a second ``config`` or
    ``uses_backend`` would replace the first: it marks the plugin broken). A plugin whose
    ``uses_backend`` names a backend no installed plugin registers is broken too, naming the
    known backends.
    """
