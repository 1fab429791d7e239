"""The toy bell with three named learners, for the tests of named learners, sweeps and claims.

``bell`` (default) is the toy's learner; ``late`` plays ``30 + 5 * seed`` ms late (a worse
baseline whose lateness varies over seeds); ``flaky`` fails on seed 1 (a failing cell); ``slow`` takes 2 s longer; ``wide`` asks a sweep for 2
cores (``cpus_per_run``) and records what Ray gave it.
"""

from __future__ import annotations

import os
from pathlib import Path

from conftest import toy_source, write_distribution

EXTRA = '''

class LateLearner(BellLearner):
    """The toy learner, playing 30 + 5 * seed ms late."""

    def fit(self, experience, context) -> None:
        super().fit(experience, context)
        self.delay_s -= 0.030 + 0.005 * int(context.seed)


class SlowLearner(BellLearner):
    """The toy learner, taking 2 s longer (a cell to interrupt)."""

    def explore(self, world, target, context):
        import time

        time.sleep(2.0)
        return super().explore(world, target, context)


class WideLearner(BellLearner):
    """The toy learner, whose runs ask a sweep for 2 cores (the plugin's cpus_per_run); it
    records what Ray gave its cell in ``experience/assigned.json``."""

    def explore(self, world, target, context):
        import sys

        ray = sys.modules.get("ray")  # a Ray worker has it; importing it here would set Ray up
        if ray is not None and ray.is_initialized():  # before a test's own start_ray
            given = ray.get_runtime_context().get_assigned_resources()
            (Path(context.workdir) / "assigned.json").write_text(json.dumps(given))
        return super().explore(world, target, context)


class FlakyLearner(BellLearner):
    """The toy learner, failing on seed 1."""

    def explore(self, world, target, context):
        if int(context.seed) == 1:
            raise PluginError("flaky learner fails on seed 1")
        return super().explore(world, target, context)
'''


def write_score(path: Path) -> Path:
    """A MIDI score of three A4 notes at 0.5, 1.5 and 2.5 s."""
    import pretty_midi

    midi = pretty_midi.PrettyMIDI()
    piano = pretty_midi.Instrument(0)
    for onset in (0.5, 1.5, 2.5):
        piano.notes.append(pretty_midi.Note(100, 69, onset, onset + 0.4))
    midi.instruments.append(piano)
    midi.write(str(path))
    return path


def toy_learners_source(score: Path | None = None) -> str:
    """The toy bell's source with learners ``bell`` (default), ``late`` and ``flaky`` (and
    ``score`` as its default target)."""
    text = toy_source()
    hook = "@musician.hookimpl"
    head, tail = text.split(hook)
    tail = tail.replace("    registrar.learner(BellLearner)\n",
                        "    registrar.learner(BellLearner, name='bell', default=True)\n"
                        "    registrar.learner(LateLearner, name='late')\n"
                        "    registrar.learner(FlakyLearner, name='flaky')\n"
                        "    registrar.learner(SlowLearner, name='slow')\n"
                        "    registrar.learner(WideLearner, name='wide')\n"
                        "    registrar.cpus_per_run(lambda config, learner: 2.0 if learner == 'wide' else 1.0)\n")
    if score:  # in place of the toy's own default target (a second call would break it)
        own = "    registrar.default_target(score=Path(__file__).with_name(SCORE_FILE))\n"
        assert own in tail
        tail = tail.replace(own, f"    registrar.default_target(score={str(score)!r})\n")
    return head + EXTRA + "\n\n" + hook + tail


def install_toy_learners(root: Path) -> dict[str, str]:
    """Install the toy as plugin ``bells`` under ``root``; returns an environment whose
    PYTHONPATH finds it (for subprocesses and Ray workers)."""
    root.mkdir(parents=True, exist_ok=True)
    score = write_score(root / "score.mid")
    write_distribution(root, "toy-bells-learners", {"bells": "toy_bells_learners"},
                       {"toy_bells_learners": toy_learners_source(score)})
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
