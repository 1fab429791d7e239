"""Melodies with a strike repertoire: one learnt strike per loudness level (issue 16, item 6).

The paper learns one strike and replays it for every note of Twinkle (V-D). A melody with
dynamics needs several: :class:`StrikeRepertoire` learns one strike per level of
``repertoire_peaks``, each on the plugin's human reference recording scaled so that its strike
peaks at that level (the same key, the same shape, another loudness), with the strike learner
it is built on (PPO for ``--learner repertoire``, the open-loop grid search for
``--learner repertoire_scripted``).

A melody is given as a score (``--score melody.mid``: each note's target peak is its
velocity / 127, the evaluator's own reading of a score) or heard (``--target melody.wav``):
the repertoire hears the target with the core's transcriber (:func:`musician.hearing.transcribe`,
its :meth:`StrikeRepertoire.extractor`) for which notes sound and when, and a heard note's
target peak is the recording's peak at its onset (:func:`strike_peak_at`, the window of the
plugin's strike detector): the plugin's own measure of how hard a bar was struck, the one its
rewards and scores use (the transcriber's attack loudness depends on the bar by up to 12 dB for
one strike strength on this instrument, measured). Every note is played with the level nearest its target
peak (:func:`nearest_level`), closed loop from rest over its bar, as Twinkle is
(:mod:`~musician_xylophone_psyonic.melody`); its 2-s episode is placed so that the strike falls
at the note's onset, and the episodes are summed into the performance (each bar rings on while
the next note sounds; the arm's motion between bars is not simulated). Every note is scored
with the plugin's melody metrics (loudness error against the note's target peak, timing, one
strike, clipping, pitch); the runner adds the core's common melody metrics (note accuracy,
onset difference, dynamics) on the transcribed performance.

The strike metrics of the evaluator (amplitude error etc.) are computed on 2-s slices of the
melody against the target's first 2 s; for a melody they mean little (the melody metrics do).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from musician.errors import PluginError, TargetError
from musician.interfaces import PerceptExtractor, RunContext
from musician.persist import load_model, save_model
from musician.types import Audio, NoteEvent, Take, Target

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.learner import PPOLearner, play_episode
from musician_xylophone_psyonic.scripted import ScriptedStrike

FORMAT = "musician-xylophone-psyonic-repertoire-1"
MODEL_FILE = "repertoire.json"
log = logging.getLogger(__name__)
TIMING_TRIALS = 3
"""Closed-loop trials that time each learnt strike (see :attr:`Level.strike_time_s`)."""


class CoreEars(PerceptExtractor):
    """The core's transcriber (any monophonic recording): notes with onset, pitch, loudness;
    only notes at a bar's pitch are kept (see :meth:`extract`)."""

    def __init__(self, config: XylophoneConfig) -> None:
        self.config = config

    def extract(self, audio: Audio) -> list[NoteEvent]:
        """The notes :func:`musician.hearing.transcribe` hears in ``audio`` at the pitch of one of
        the bars. The others are left out with a warning: on a xylophone's sound the transcriber
        also hears the bars' inharmonic partials and the room as notes (the human reference
        ``amp06_013.wav``: B6, and an F#5 0.5 s later, 13 dB quieter); a melody is therefore
        heard in the bars' key, not transposed."""
        from musician.hearing import transcribe

        notes = list(transcribe(audio).notes)
        bars = set(self.config.bar_notes)
        kept = [n for n in notes if n.pitch in bars]
        if len(kept) < len(notes):
            log.warning("left out %d heard note(s) that are no bar of the xylophone: %s",
                        len(notes) - len(kept), sorted({n.pitch for n in notes if n.pitch not in bars},
                                                       key=lambda p: -1 if p is None else p))
        return kept

    def hears_target(self, audio: Audio) -> bool:
        """No: the core's transcriber hears the target before exploring."""
        return False


@dataclass(frozen=True)
class Level:
    """One strike of the repertoire: its reference peak, when it sounds, how loud it sounds."""

    peak: float
    """Peak amplitude (full scale 1) of the level's reference strike."""
    strike_time_s: float
    """When the learnt strike sounds within its 2-s episode: the median over
    :data:`TIMING_TRIALS` closed-loop trials (the hand's latency included), used to start each
    note's episode so that its strike falls on the note's onset."""
    played_peak: float
    """The learnt strike's heard peak (median over the same trials)."""


def level_reference(reference: np.ndarray, sr: int, peak: float, config: XylophoneConfig) -> np.ndarray:
    """``reference`` scaled so that its first heard strike peaks at ``peak``."""
    from musician_xylophone_psyonic.percepts import detect_strikes

    heard = detect_strikes(np.asarray(reference, np.float64), sr, config)
    if not len(heard):
        raise PluginError("no strike heard in the repertoire's reference recording")
    return np.asarray(reference, np.float64) * (peak / float(heard.amplitudes[0]))


def strike_peak_at(y: np.ndarray, sr: int, onset_s: float) -> float:
    """Peak |amplitude| of ``y`` in the strike detector's window around ``onset_s``."""
    from musician_xylophone_psyonic.percepts import STRIKE_WINDOW_S

    a = max(0, int((onset_s + STRIKE_WINDOW_S[0]) * sr))
    b = min(len(y), int((onset_s + STRIKE_WINDOW_S[1]) * sr))
    return float(np.max(np.abs(y[a:b]))) if b > a else 0.0


def target_peak(note: NoteEvent, audio: Audio | None) -> float:
    """A note's target peak: the target recording's peak at its onset when the note was heard
    in one, else (a score) its velocity / 127."""
    if audio is not None:
        return strike_peak_at(np.asarray(audio.samples, np.float64), audio.sample_rate,
                              float(note.onset_s))
    return float(note.velocity) / 127.0


def nearest_level(peak: float, levels: Sequence[Level]) -> int:
    """Index of the level whose reference peak is nearest ``peak`` (in dB: loudness is heard
    in ratios)."""
    return int(np.argmin([abs(np.log(lv.peak / max(peak, 1e-6))) for lv in levels]))


class StrikeRepertoire(PPOLearner):
    """One strike learner per loudness level; melodies played with the nearest level."""

    strike_learner: type = PPOLearner

    def __init__(self, config: XylophoneConfig, instrument: Any, actuator: Any, extractor: Any) -> None:
        super().__init__(config, instrument, actuator, extractor)
        self.levels: list[Level] = []
        self.strikes: list[PPOLearner] = []
        self._notes: list = []
        self._melody: Audio | None = None
        self._reference: Audio | None = None

    def new_strike(self) -> PPOLearner:
        """A fresh strike learner of this repertoire's kind."""
        return self.strike_learner(self.config, self.instrument, self.actuator, self._extractor)

    def extractor(self) -> PerceptExtractor:
        """The core's transcriber hears the target melody and the performance."""
        return CoreEars(self.config)

    def explore(self, world: Any, target: Target, context: RunContext) -> Any:
        """Learn one strike per level of ``repertoire_peaks`` (see the module docstring)."""
        if target.audio is not None:
            self.remember_target(target)
        reference = self._default_reference()
        sr = reference.sample_rate
        self.levels, self.strikes = [], []
        for i, peak in enumerate(self.config.repertoire_peaks):
            y = level_reference(reference.samples, sr, float(peak), self.config)
            workdir = Path(context.workdir) / f"level_{i}"
            workdir.mkdir(parents=True, exist_ok=True)
            sub = RunContext(context.seed, np.random.default_rng([context.seed, i]),
                             context.progress, workdir)
            strike = self.new_strike()
            strike.explore(world, Target(Audio(y.astype(np.float32), sr), (), f"level {peak}"), sub)
            strike.fit(None, sub)
            self.strikes.append(strike)
            timing_seeds = [int(x) for x in sub.rng.integers(2 ** 31 - 1, size=TIMING_TRIALS)]
            self.levels.append(self.measure_level(world, strike, float(peak), timing_seeds))
        self.env_steps = sum(s.env_steps for s in self.strikes)
        return {"levels": [lv.peak for lv in self.levels], "env_steps": self.env_steps}

    def measure_level(self, world: Any, strike: PPOLearner, peak: float, seeds: Sequence[int]) -> Level:
        """The :class:`Level` of a learnt ``strike``: medians over closed-loop episodes from
        rest over the strike bar (``seeds``) of when it sounds and of its heard peak (a strike
        that never sounds: half an episode and 0, with a warning)."""
        from musician_xylophone_psyonic.percepts import detect_strikes

        env = self.make_env(world, self._default_reference())
        times, peaks = [], []
        for seed in seeds:
            y = self.play_note(env, strike, self.config.strike_note, seed)
            heard = detect_strikes(y, env.sample_rate, self.config)
            if len(heard):
                times.append(float(heard.times_s[0]))
                peaks.append(float(heard.amplitudes[0]))
        if not times:  # its notes will be scored as missed
            log.warning("the strike learnt for level %s never sounded in %d trials", peak, len(seeds))
            return Level(peak, 0.5 * self.config.episode_s, 0.0)
        return Level(peak, float(np.median(times)), float(np.median(peaks)))

    @staticmethod
    def play_note(env: Any, strike: PPOLearner, note: int, seed: int) -> np.ndarray:
        """One closed-loop episode of ``strike`` from rest over ``note``'s bar; its audio."""
        play_episode(env, strike.episode_actor(), int(seed), {"note": int(note)})
        return env.episode_audio()

    def _default_reference(self) -> Audio:
        """The control's default reference recording, read once."""
        if self._reference is None:
            from musician_xylophone_psyonic.env import DEFAULT_TARGETS, read_reference

            sr = self.instrument.sample_rate
            samples = read_reference(DEFAULT_TARGETS[self.config.control], sr)
            self._reference = Audio(samples.astype(np.float32), sr)
        return self._reference

    def fit(self, experience: Any, context: RunContext) -> None:
        """Nothing more to fit: every level's strike was learnt in :meth:`explore`."""
        if not self.strikes:
            raise PluginError("no strike repertoire was learnt", hint="run explore() first")

    def save(self, directory: Path) -> None:
        """``repertoire.json`` (the levels) and each level's strike in ``level_<i>/``."""
        if not self.strikes:
            raise PluginError("no strike repertoire to save", hint="train it first")
        directory = Path(directory)
        for i, strike in enumerate(self.strikes):
            (directory / f"level_{i}").mkdir(parents=True, exist_ok=True)
            strike.save(directory / f"level_{i}")
        save_model(directory / MODEL_FILE, FORMAT,
                   {"control": self.config.control, "strike_learner": self.strike_learner.__name__,
                    "levels": [vars(lv) for lv in self.levels], "env_steps": self.env_steps})

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s files; PluginError for missing or foreign ones."""
        from musician_xylophone_psyonic.scripted import require_control

        data = load_model(Path(directory) / MODEL_FILE, FORMAT, required=("control", "levels"))
        require_control(data, self.config.control, directory)
        if data.get("strike_learner") != self.strike_learner.__name__:
            raise PluginError(f"{directory} holds a repertoire of {data.get('strike_learner')} "
                              f"strikes, not {self.strike_learner.__name__}",
                              hint="load it with the learner that made it")
        try:
            levels = [Level(float(lv["peak"]), float(lv["strike_time_s"]), float(lv["played_peak"]))
                      for lv in data["levels"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise PluginError(f"{MODEL_FILE} holds no repertoire levels: {exc}") from None
        strikes = []
        for i in range(len(levels)):
            strike = self.new_strike()
            strike.load(Path(directory) / f"level_{i}")
            strikes.append(strike)
        self.levels, self.strikes = levels, strikes
        self.env_steps = int(data.get("env_steps", 0))

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """``(onset_s, [note, level, target_peak])`` per note of the target's melody (heard or
        from the score). PluginError without a repertoire; TargetError for a target without
        notes or with a note that is not a bar."""
        if not self.strikes:
            raise PluginError("no strike repertoire", hint="train or load one first")
        self.check_target(target)
        notes = [n for n in target.percepts if n.pitch is not None]
        if not notes:
            raise TargetError("the target holds no notes to play",
                              hint="give a melody as --score FILE or --target melody.wav")
        plan = []
        for note in notes:
            peak = target_peak(note, target.audio)
            plan.append((round(float(note.onset_s), 6),
                         [int(note.pitch), nearest_level(peak, self.levels), round(peak, 6)]))
        return plan

    def perform(self, world: Any, plan: list[tuple[float, Any]], context: RunContext) -> Take:
        """Every planned note closed loop from rest over its bar with its level's strike, its
        strike placed at the note's onset; the summed melody and the per-note scores."""
        from musician_xylophone_psyonic.melody import score_note

        env = self.make_env(world, self._default_reference())
        sr = env.sample_rate
        episode_n = int(round(self.config.episode_s * sr))
        seeds = [int(s) for s in context.rng.integers(2 ** 31 - 1, size=len(plan))]
        starts = [max(0, int(round((onset - self.levels[action[1]].strike_time_s) * sr)))
                  for onset, action in plan]
        melody = np.zeros((max(starts) if starts else 0) + episode_n)
        scores, notes = [], []
        for (onset, (note, level, peak)), start, seed in zip(plan, starts, seeds):
            y = self.play_note(env, self.strikes[int(level)], int(note), seed)[:episode_n]
            melody[start:start + len(y)] += y
            # timing against the note's onset, within this note's episode
            score = score_note(y, sr, int(note), float(peak), float(onset) - start / sr, self.config)
            scores.append(score)
            notes.append({"onset_s": float(onset), "level": int(level), "target_peak": float(peak)})
        self._melody_scores, self._notes = scores, notes
        self._melody = Audio(melody.astype(np.float32), sr)
        return Take(self._melody, {}, 0.0, plan)

    def report(self) -> dict[str, Any]:
        """The levels, every level's training figures, and the melody's per-note scores."""
        from musician_xylophone_psyonic.melody import as_dicts, summary

        scores = getattr(self, "_melody_scores", [])
        per_note = [{**n, **s} for n, s in zip(self._notes, as_dicts(scores))]
        return {"repertoire_levels": [vars(lv) for lv in self.levels],
                "train_episodes": sum(len(s.log.episodes) for s in self.strikes),
                "env_steps": self.env_steps,
                "level_reports": [{k: v for k, v in s.report().items() if k != "learning_curve"}
                                  for s in self.strikes],
                "melody_notes": per_note, **summary(scores), "episode_s": self.config.episode_s}

    def artifacts(self) -> Mapping[str, Audio]:
        """``melody``: the performance."""
        return {"melody": self._melody} if self._melody is not None else {}


class ScriptedRepertoire(StrikeRepertoire):
    """The repertoire with the open-loop grid search's strike for every level."""

    strike_learner = ScriptedStrike
