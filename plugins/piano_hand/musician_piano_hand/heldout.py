"""Held-out melodies (issue 14, item 3): a seeded procedural melody generator and two fixed sets.

M1-M3 were used to develop the hearing (flux band, octave folding, voicing, learning rates,
``reference_percentile``), so they cannot also report it. The generator composes melodies the
development never saw:

- pitches drawn from the keyboard's keys (a random walk of steps of at most two keys, with leaps
  now and then);
- a tempo drawn uniformly in 60-140 BPM per melody;
- note values of 1/2, 1, 1.5 and 2 beats; eighths only while an eighth lasts at least
  ``MIN_IOI_S`` (the paper's 200 ms percepts assume andante; the hand needs
  ``key_recovery_s`` before the same key again), so at most 100 BPM for eighths;
- continuous dynamics: a phrase contour (a random walk of MIDI velocity, reflected into 28-122)
  plus per-note variation, so velocities fall anywhere in the bins, not at their centres.

Each set is a few melodies one after another in one recording (the runner hears one target):
``dev`` (generator seeds 1000-1003) for tuning and a test set that is only reported: ``test``
(seeds 2000-2003) until it had been scored six times with choices made in between, so that it
tested nothing unseen any more; since then ``test_s10`` (seeds 5000-5003, 48 notes), scored by
``musician verify`` after the configuration was frozen (session 10) and a second time after
session 11's per-recording spread. It is also the plugin's default target, so every default run
reports a figure on it: read those as test figures, and choose nothing by them. ``dev2`` (seeds 6000-6007, 96 notes) is more development
data. For the two-octave keyboard (``keys = "C3-C5"``, issue 14 item 4) likewise
``dev_c3c5`` (seeds 3000-3003) and ``test_c3c5`` (4000-4003): chromatic C3-C5, 60-100 BPM. The configuration was frozen (issue 14) before the test set was first scored.
``test_c3c5`` is retired after three scorings (choices made in between); ``test_s10_c3c5``
(seeds 7000-7003, 48 notes like it) is the fresh two-octave test set, scored once with the
configuration frozen. ``test_s11_dyn`` (seeds 8000-8007, 96 notes like ``dev2``) is the held-out
source of the nine dynamics cases of ``scripts/measure_dynamics.py``, scored once;
``test_s14_dyn`` (seeds 9000-9007) is its fresh successor for session 14, scored once, and
``test_s15_dyn`` (seeds 9100-9107) session 15's, scored once and since session 16 development data
(its notes were read to find why it heard v^3 at 0.44); ``test_s16_dyn`` (seeds 9200-9207) and
``test_s17_dyn`` (9300-9307) session 16's two, each scored once and since session 17 development
data; ``test_s18_dyn`` (9400-9407), reserved by session 17, was rendered and scored once in session
18 (s18piano, frozen a483b1f), development data since; ``test_s19_dyn`` (9500-9507), reserved by
session 18's second round, was rendered and scored once at the end of session 18 (the lead, main
57ca579), development data since; ``test_s20_dyn`` (9600-9607), reserved by session 18, was rendered
and scored once in session 19 (s19piano, frozen 6e8f08a), development data since; ``test_s21_dyn``
(9700-9707), reserved by session 19, was rendered and scored once in session 21 (s21piano, frozen
277f7a7), development data since; ``test_s22_dyn`` (9800-9807), reserved by session 21, was rendered
and scored once in session 22 (the lead, main a33f7ff), development data since; ``test_s23_dyn``
(9900-9907), reserved by session 22, was scored once in session 26 (the lead, main 0a1a5b2),
development data since; ``test_s24_dyn`` (10000-10007) is reserved as the next fresh set, not rendered
and not scored. ``dev3`` (seeds 6100-6107, the design
of ``dev2``) is more development data, first used in session 15 to confirm a choice made on
``dev`` and ``dev2``; ``dev4`` (seeds 6200-6207, the same design) likewise, first used in session
15's second round.
``plugins/piano_hand/scripts/render_heldout.py`` renders them from real piano samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_IOI_S = 0.3
"""Shortest time between two onsets of a generated melody (s)."""
VELOCITY_RANGE = (28.0, 122.0)
"""MIDI velocities of the dynamics contour."""
SET_SEEDS = {"dev": (1000, 1001, 1002, 1003), "test": (2000, 2001, 2002, 2003),
             "dev_c3c5": (3000, 3001, 3002, 3003), "test_c3c5": (4000, 4001, 4002, 4003),
             "test_s10": (5000, 5001, 5002, 5003), "dev2": tuple(range(6000, 6008)),
             "dev3": tuple(range(6100, 6108)), "dev4": tuple(range(6200, 6208)),
             "test_s10_c3c5": (7000, 7001, 7002, 7003),
             "test_s11_dyn": tuple(range(8000, 8008)),
             "test_s14_dyn": tuple(range(9000, 9008)),
             "test_s15_dyn": tuple(range(9100, 9108)),
             "test_s16_dyn": tuple(range(9200, 9208)),
             "test_s17_dyn": tuple(range(9300, 9308)),
             "test_s18_dyn": tuple(range(9400, 9408)),
             "test_s19_dyn": tuple(range(9500, 9508)),
             "test_s20_dyn": tuple(range(9600, 9608)),
             "test_s21_dyn": tuple(range(9700, 9708)),
             "test_s22_dyn": tuple(range(9800, 9808)),
             "test_s23_dyn": tuple(range(9900, 9908)),
             "test_s24_dyn": tuple(range(10000, 10008))}
"""Generator seeds of the melodies of each held-out set. ``test`` is retired (scored six times,
with choices made in between); ``test_s10`` is the fresh test set that replaced it (seeds no split
used before; four melodies, 48 notes like ``test``, so that the default run and ``musician check``,
which hear the default target, take no longer; one note is 2.1 points of accuracy); ``dev2``
(eight more development melodies) checks on melodies other than ``dev``'s whether a choice made
on the development set carries over, before the test set is scored. ``test_c3c5`` is retired
likewise (scored three times, with choices made in between); ``test_s10_c3c5`` replaces it (seeds
no split used before; four C3-C5 melodies, 48 notes, the same design). ``test_s11_dyn`` (seeds
no split used before; eight melodies, 96 notes, the keys and tempi of ``dev2``) is the held-out
source of ``scripts/measure_dynamics.py``'s nine dynamics cases, scored once (``--heldout``) with
the hearing frozen, after session 11 chose its recording-spread hearing on the cases rendered
from ``dev`` and ``dev2``. ``test_s14_dyn`` (seeds 9000-9007, no split used before; the design of
``test_s11_dyn``) replaces it for session 14's change, which was designed after
``test_s11_dyn``'s figures had been read; scored once with the hearing frozen. ``test_s15_dyn``
(seeds 9100-9107, no split used before; the same design) likewise for session 15's change;
``dev3`` (seeds 6100-6107) is development data of that design, the check of a choice made on
``dev`` and ``dev2`` before the held-out set is scored; ``dev4`` (seeds 6200-6207) more of it.
``test_s15_dyn`` has been development data since session 16, which read its notes after its one
scoring; ``test_s16_dyn`` (seeds 9200-9207, no split used before; the same design) is session 16's
fresh held-out set, scored once for the clip after the spread; ``test_s17_dyn`` (seeds 9300-9307, the
same design) was scored once in session 16 (s16place, frozen f565cb8: the weak-onset confirmation with
the found soft notes left out of the placement). ``test_s16_dyn`` and ``test_s17_dyn`` count as
development data since (session 17 read them note by note); ``test_s18_dyn`` (seeds 9400-9407, no
split used before; the same design) is session 17's fresh held-out set, rendered and scored once in
session 18 after the freeze a483b1f (``placement_measured_bands``), and development data since (session
18's second round read it note by note). ``test_s19_dyn`` (seeds 9500-9507, no split used before; the
same design), reserved by session 18's second round, was rendered and scored once at the end of
session 18 (main 57ca579, both placement changes) and is development data since. ``test_s20_dyn``
(seeds 9600-9607, no split used before; the same design), reserved by session 18, was rendered and
scored once in session 19 (s19piano, frozen 6e8f08a, the room told by its decays) and is development
data since. ``test_s21_dyn`` (seeds 9700-9707, no split used before; the same design), reserved as the next
fresh held-out set, was rendered and scored once in session 21 (s21piano, frozen 277f7a7) and is
development data since. ``test_s22_dyn`` (seeds 9800-9807, no split used before; the same design),
reserved by session 21, was rendered and scored once in session 22 (the lead, main a33f7ff, main's
placement) and is development data since. ``test_s23_dyn`` (seeds 9900-9907, no split used before;
the same design), reserved by session 22, was scored once in session 26 (the lead, main 0a1a5b2) and is
development data since. ``test_s24_dyn`` (seeds 10000-10007, no split used before; the same design) is
reserved as the next fresh held-out set: **not rendered, not scored** (render it alone,
``render_heldout.py --sets test_s24_dyn``, after a freeze)."""
WIDE_KEYS = tuple(range(48, 73))
"""Keys of the two-octave sets (``keys = "C3-C5"``, chromatic)."""
WIDE_BPM = (60.0, 100.0)
"""Tempi of the two-octave sets (issue 14's requirement: up to 100 BPM)."""
GAP_S = 2.0
"""Silence between two melodies of a set (s)."""
LEAD_IN_S = 1.0
"""Silence before a set's first note (s)."""


@dataclass(frozen=True)
class GeneratedNote:
    """One note of a generated melody: onset and duration (s), MIDI pitch and velocity."""

    onset_s: float
    pitch: int
    velocity: int
    duration_s: float


def generate_melody(seed: int, pitches: tuple[int, ...] = (48, 50, 52, 53), n_notes: int = 12,
                    bpm_range: tuple[float, float] = (60.0, 140.0),
                    articulation: float = 0.9) -> tuple[float, list[GeneratedNote]]:
    """A random melody of ``n_notes`` on ``pitches`` from ``seed``; returns (BPM, notes), the
    first note at 0 s."""
    rng = np.random.default_rng(seed)
    bpm = float(rng.uniform(*bpm_range))
    beat_s = 60.0 / bpm
    values = [0.5, 1.0, 1.5, 2.0] if 0.5 * beat_s >= MIN_IOI_S else [1.0, 1.5, 2.0]
    weights = np.array([2.0, 4.0, 1.0, 1.5][-len(values):])
    lo, hi = VELOCITY_RANGE
    index = int(rng.integers(len(pitches)))
    contour = float(rng.uniform(lo, hi))
    notes: list[GeneratedNote] = []
    t = 0.0
    for _ in range(n_notes):
        beats = float(rng.choice(values, p=weights / weights.sum()))
        velocity = contour + rng.normal(0.0, 8.0)
        velocity = int(np.clip(round(velocity), 1, 127))
        notes.append(GeneratedNote(t, int(pitches[index]), velocity,
                                   articulation * beats * beat_s))
        t += beats * beat_s
        step = int(rng.choice([-2, -1, 1, 2], p=[0.2, 0.3, 0.3, 0.2]))
        if rng.uniform() < 0.15:
            step = int(rng.integers(-(len(pitches) - 1), len(pitches)))
        index = int(np.clip(index + step, 0, len(pitches) - 1))
        contour += rng.normal(0.0, 18.0)
        while not lo <= contour <= hi:  # reflect into the range
            contour = 2 * lo - contour if contour < lo else 2 * hi - contour
    return bpm, notes


def melody_set(name: str, pitches: tuple[int, ...] = (48, 50, 52, 53)) -> list[GeneratedNote]:
    """The notes of held-out set ``name`` (``"dev"`` or ``"test"``), melodies one after another
    with ``GAP_S`` between them, the first note at ``LEAD_IN_S``."""
    if name not in SET_SEEDS:
        raise ValueError(f"unknown held-out set {name!r}; sets: {', '.join(SET_SEEDS)}")
    bpm = (60.0, 140.0)
    if name.endswith("_c3c5"):  # the two-octave sets: C3-C5, at most 100 BPM
        pitches, bpm = WIDE_KEYS, WIDE_BPM
    out: list[GeneratedNote] = []
    start = LEAD_IN_S
    for seed in SET_SEEDS[name]:
        _, notes = generate_melody(seed, pitches, bpm_range=bpm)
        out.extend(GeneratedNote(start + n.onset_s, n.pitch, n.velocity, n.duration_s)
                   for n in notes)
        start = out[-1].onset_s + out[-1].duration_s + GAP_S
    return out
