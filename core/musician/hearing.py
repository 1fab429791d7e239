"""Hearing in the core: transcribe a monophonic recording of any instrument into a :class:`Score`.

The transcriber is librosa's probabilistic YIN (pYIN, Mauch & Dixon 2014) for the fundamental
frequency (computed by :mod:`musician.pyin`: the same track bit for bit, in about a sixth of
librosa's time; session 21), and an onset detector on the spectral flux of a log-magnitude mel
spectrogram (librosa's ``onset_strength``) for where notes begin. Each note runs from one onset
to the next (or to where the sound fades); its pitch is the median pYIN pitch over its voiced
frames, rounded to the nearest MIDI number. On top of that, from the magnitude spectrogram:

* a pitch change without an attack (legato) starts a note where the new pitch's partials rise;
* an attacked note whose own partials swelled before its onset (blown, bowed) begins where they
  did, on a 46 ms-window spectrogram (:func:`swell_start`; the 186 ms one smears onsets);
* a legato note's rise is measured on its *own* partials (those the note before does not share;
  ``legato_own_rise``), and a legato "change" whose own partials lie more than
  ``legato_own_below_db`` under the old note's own is that note's leak into the next semitone (a
  struck note decaying that pYIN hears sharp), not a note;
* a legato note begins where its *own* partials (those not shared with the note it follows, whose
  pitch is the one pYIN heard before the new pitch's glide) were last ``legato_onset_db`` below
  their settled level (else at their last minimum), or where the level dips if it has none of
  its own (a note a twelfth above); a semitone step after a louder note, no earlier than where
  that note's own partials peak (``legato_after_old_peak``: its skirt fills the new band till then);
* a legato note whose pitch pYIN hears only after frames with none (a soft note growing out of
  the last one's release) is searched for back across those frames too, and back across a pitch
  change that was no note (pYIN's glide through the semitone between the two: session 12, a pp
  flute note after an ff one, both lost before);
* a heard pitch is checked against the spectrum at the attack (:func:`pitch_with_its_fundamental`):
  the octave above if nothing is at its fundamental (pYIN's period doubling), a semitone
  neighbour if that one's fundamental is far stronger, the partial that rose if nothing is at
  its partials 1-3 (a dyad's common subharmonic, :func:`dyad_note_heard_as_subharmonic`), and
  the pitch an octave, a twelfth, two octaves or two octaves and a third above if that one has
  the most harmonic salience in the spectrum that rose (:func:`relative_with_most_salience`:
  pYIN hearing a subharmonic of a high koto note whose 2nd partial is the stronger; session 13);
* a sound from the file's start that never rises out of the recording's noise floor is not a
  note (a microphone's hum, :func:`noise_floor_db`);
* a weak onset at the pitch heard just before counts where the level rises ``repeat_rise_db``
  before the next strong onset (a note blown again out of its own release), and an attack at the
  last note's pitch is a new note where the level fell ``repeat_dip_db`` into it (a bow change);
* a note repeated at the same pitch begins where the level began its unbroken rise
  (:func:`rise_start`), up to ``swell_s`` before the onset detector's backtracked onset;
* a weak onset counts where a new pitch's fundamental rises (a soft note under a louder one still
  ringing), and such a masked note takes the pitch that rose, not pYIN's mixture (unless that
  one's fundamental did not rise and pYIN's did, :func:`pyin_pitch_rose_instead`); a bowed or
  blown note that swells (its fundamental rises only within ``slow_attack_s``) takes the pitch
  pYIN hears once it has settled (or, if pYIN never settles, the pitch whose fundamental rose
  most over ``settle_s``); a note pYIN leaves unvoiced, lasting as long as a settled
  pitch and with harmonics, is named by the spectrum that rose;
* a flux peak with neither a level rise nor a new partial is noise; two segments of one pitch
  with no new attack between them are joined, and so is a segment in which pYIN still hears the
  last note (or its lower octave) and all that rose are that note's partials (a blown note's
  timbre swelling);
* what a robot's recording holds besides its notes is not a note (issue 13): a knock of the room
  (a sound dying far faster than the recording's other sounds, without harmonics), an attack
  that added nothing at the pitch heard (a knock over a string still ringing), and a note still
  ringing heard again as a louder one fades (no rise of its partials); a pitch heard whose
  fundamental did not rise is checked against its 3rd and 4th harmonics (pYIN's subharmonic of
  two strings ringing together); a knock dying ``fast_knock_decay_db`` faster than the median
  is one even with its harmonic bands lifted by its click (``fast_knock_harmonic_db``); a weak
  onset within ``early_attack_s`` (half the long window) before a strong one, at which the level
  did not rise, is that attack seen early, not a note;
* an attack at the last note's pitch is a new note where that pitch's own fundamental rose
  ``repluck_rise_db`` from its dip (a string plucked again softly under louder ones ringing),
  or where the sound had decayed freely and stops at the attack (``stopped_repluck``: a ringing
  string stopped and plucked again more softly, its new sound under the old one's).
* a masked note whose own partials are more than ``faint_masked_db`` below the sound at its
  attack is the louder note's leak into a neighbouring pitch (a flute's vibrato), not a note;
* a knock is also read at the one tone that rose where that is not the pitch heard
  (``knock_tone``: pYIN names a pure tone an octave under, whose harmonic bands then hold the
  tone itself).
* a soft note growing under a louder one's release, whose weak flux peak rises too slowly to
  confirm and whose pitch pYIN does not hear settle at once, begins where its own fundamental
  is half-way up a rise of ``soft_onset_rise_db`` (:func:`soft_onsets_under_release`, at the
  flux peaks of ``faint_onset_threshold``; on from session 14: a pp violin or flute note right
  after an ff one).
* a weak onset at a new pitch whose fundamental rises ``weak_onset_rise_db`` only over
  ``early_attack_s`` (the 186 ms window takes that long to take in an attack), from a level that
  held steady before, is a note too, and begins at its flux peak (:func:`slow_weak_rise`,
  ``weak_onset_steady_db``; on from session 15: a pp piano note struck while a louder one rings).

Loudness of a note is its own (:func:`note_loudness_db`, ``HearingSettings.own_loudness``, the
default): the largest power of its partials in the first ``attack_window_s`` seconds after its
onset, less what they held before the onset, in dB re full scale (dBFS), which another note still
ringing does not raise; with ``own_loudness=False`` it is the whole mixture's largest RMS level
in that window. The MIDI velocity is estimated from it by inverting the General-MIDI loudness
curve ``L = L_127 + 40 log10(v / 127)`` with ``L_127`` = :data:`OWN_VELOCITY_127_DBFS`
(:data:`VELOCITY_127_DBFS` for the mixture); on a recording of arbitrary gain only the
velocities' order and differences mean anything.

Chords are reduced to their top voice (:func:`chord_pitches`: iterative harmonic salience on the
spectrum that rose at the onset), with a warning that gives the count. Settings were tuned on the
development split of ``tests/fixtures/hearing`` (and, from session 7 on, on 72 more development
melodies rendered the same way from seeds 101-104, from session 8 on 144 from seeds 101-108,
from session 9 on 288 from seeds 101-116, in session 13 also 144 from seeds 141-148:
``scripts/render_hearing_fixtures.py --dev-seeds``; never the test split). Where a docstring
below quotes "the test split" it is the split of seeds 13-15, retired in session 11 after three
scorings; the split of seed 301 was scored once in session 11 and retired, the split of seed 302
once in session 12 (frozen at ae26dd9; retired), the split of seed 303 once in session 13
(frozen at f6d797e; retired), the split of seed 304 once in session 14 (frozen at 2f048e1;
retired), and the split of seed 305 (``--test-seed``, the committed one) was scored once,
frozen at 89ed599 (README; sessions 14-15 tuned on seeds 101-116 and 141-148 too); the split of
seed 306 (not committed) once in session 16 with these settings (frozen at a0fffe5; session 16
tuned on seeds 101-116, 141-148 and 161-168).
Units: seconds, Hz, dBFS.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from musician.errors import AudioInputError
from musician.types import Audio, NoteEvent, Score, hz_to_midi, midi_to_hz, note_name

log = logging.getLogger(__name__)

ANALYSIS_RATE_HZ = 22050
"""Audio is resampled to this rate before analysis (pitches up to C7 stay well below Nyquist)."""
ABOVE_BAND_LOST_DB = 40.0
"""A recording that loses more than this (dB of RMS) when it is resampled to
:data:`ANALYSIS_RATE_HZ` holds its sound above the analysed band (:func:`above_analysis_band`)."""
LONG_WINDOW = 4096
"""Samples of the long (186 ms) window of the spectrogram that names notes: the shortest
recording :func:`transcribe` hears holds at least this many at :data:`ANALYSIS_RATE_HZ`."""
FRAME_RMS_WINDOW = 1024
"""Samples of the level's RMS frames (:func:`frame_rms`), each centred on its frame."""
VELOCITY_127_DBFS = -17.5
"""Attack RMS level, in dBFS, heard as MIDI velocity 127: the median over the development
fixtures of ``L - 40 log10(v / 127)`` (-17.6 dB, interquartile range -22.5 to -13.8)."""
OWN_VELOCITY_127_DBFS = -21.3
"""The same for a note's own loudness (:func:`note_loudness_db`, ``HearingSettings.own_loudness``):
-21.3 dB, interquartile range -28.1 to -15.8, on the development fixtures."""

HARMONIC_SEMITONES = frozenset({12, 19, 24, 28, 31})
"""Partials 2 to 6 of a harmonic sound, in semitones above its fundamental (rounded)."""
RELATIVE_SEMITONES = frozenset({12, 19, 24, 28})
"""Where a harmonic sound's fundamental lies above a pitch pYIN heard at its subharmonic 2-5
(semitones, rounded)."""


@dataclass(frozen=True)
class HearingSettings:
    """Parameters of :func:`transcribe` (frequencies in Hz, times in s, levels in dB)."""

    fmin_hz: float = 60.0
    """Lowest fundamental searched (about B1)."""
    fmax_hz: float = 2200.0
    """Highest fundamental searched (about C#7)."""
    hop_s: float = 0.0116
    """Analysis hop (256 samples at 22.05 kHz)."""
    pitch_resolution: float = 0.25
    """pYIN pitch-bin width in semitones."""
    onset_threshold: float = 0.06
    """Onset-strength peak prominence, as a fraction of the recording's largest onset strength."""
    min_note_s: float = 0.06
    """Shortest note; onsets closer than this are one onset."""
    silence_db: float = 40.0
    """A note ends where the level falls this far below its attack peak."""
    attack_window_s: float = 0.15
    """Window after an onset in which the note's loudness is measured."""
    weak_onset_threshold: float = 0.015
    """Prominence (same scale) of weak onsets, kept where a new pitch starts."""
    weak_onset_rise_db: float = 10.0
    """How much (dB) the new pitch's fundamental must rise at a weak onset: within 3 frames
    (35 ms), or, with ``weak_onset_steady_db``, over ``early_attack_s``."""
    weak_onset_steady_db: float = 6.0
    """dB; 0 or less turns this off. A weak onset is also kept where the new pitch's fundamental
    rises ``weak_onset_rise_db`` within ``early_attack_s`` (half the
    186 ms window that names pitches, which takes that long to take in a new attack), before
    the long window begins to hear the next strong onset, where the fundamental held steady
    before the onset: its mean over the 3 frames before lies less than this above its lowest
    over the ``early_attack_s`` before (not a swell already under way, a blown or bowed note's
    vibrato leaking into its neighbour), and the new pitch is none of the last one's partials
    2-6. A pp piano note struck under an ff one still ringing: the level does not rise, the
    flux peak is weak, and the long window's fundamental rises 10 dB only over 50-90 ms
    (development renders: 7-9 dB in 3 frames, 11-17 dB in 8). Not where a pitch 12, 19 or 24
    semitones below rose as much (the pitch that rose is that note's partial: a violin 60 whose
    2nd partial rose most). Development renders, main 4c9cf7a -> on (fixture dev split + seeds
    101-116, 306 files): piano 0.972 -> 0.976, violin 0.956 -> 0.960, 6 files better, none worse;
    seeds 141-148: violin 0.947 -> 0.952, flute 0.962 -> 0.965, xylophone 0.986 -> 0.988, 3
    better, none worse; Steinway m1-m3, the real xylophone recordings and the chords unchanged
    (README, session 15). 0 turns the longer rise off (session 14's hearing)."""
    early_attack_s: float = 0.093
    """Half the window of the 4096-sample spectrum (at 22.05 kHz) that names pitches: a strong
    attack rises in it this long before it sounds. A weak onset this close before a strong one,
    at which the level (46 ms window) did not rise ``noise_jump_db``, is that attack seen early,
    not a note (a note heard a semitone off, 70 ms before a pluck)."""
    repeat_dip_db: float = 15.0
    """An attack at the last note's pitch, rising less than ``rejoin_rise_db``, is still a new
    note where the level fell this much over ``attack_window_s`` into it (a bow change)."""
    repeat_rise_db: float = 10.0
    """A weak onset at the pitch pYIN heard just before counts where the level (RMS) rises this
    much within ``attack_window_s`` from its lowest over the frames before: the same note blown
    or bowed again out of its own release, without a gap of silence."""
    repluck_rise_db: float = 25.0
    """An attack at the last note's pitch whose level rose less than ``rejoin_rise_db`` is still
    a new note where that pitch's fundamental rose this much over ``attack_window_s``, from its
    lowest before the onset to its highest after: a string plucked again softly under louder
    ones still ringing (the mixture's level hardly moves, its own partial rises 40 dB)."""
    partial_echo_rise_db: float = 0.0
    """dB; 0 or less turns this off. A heard note whose pitch is a partial 2-6 of a note heard
    within ``partial_echo_s`` before it (12, 19, 24, 28 or 31 semitones above), or one such
    subharmonic of it (as far below), is dropped where its own fundamental rose less than this
    at its onset (the most over ``early_attack_s`` after it against the 3 frames before): the
    ringing note's partial, or a subharmonic artefact, named as a note, not a new one (the core
    hearing a guzheng take; session 18, :func:`without_partial_echoes`). Not kept: at 10 dB with
    ``partial_echo_s`` = 1.5 s, the 24 guzheng dev takes' mean melody note accuracy 0.9115 ->
    0.9204, but on the 594 hearing dev files koto's F1 0.9805 -> 0.9794 and one file -0.099 (a
    koto 84 an octave over a 72, struck twice, dropped: a real note whose fundamental hardly
    rose over the ringing partial; README, session 18 third round)."""
    partial_echo_s: float = 3.0
    """How long (s) a heard note counts as still ringing for ``partial_echo_rise_db``."""
    stopped_repluck: bool = True
    """An attack at the last note's pitch with no level rise, no new partial and no other pitch
    swelling (:func:`slow_attack_pitch`), dropped as a flux peak in noise (or as a knock through
    the ringing note, or joined to it), is still a new note where the old sound had
    decayed freely and then stopped (:func:`stopped_and_plucked_again`): a ringing string
    stopped by the plectrum and plucked again more softly (koto's soft re-plucks of a high note,
    whose new sound lies under the old one's; session 18)."""
    string_repluck_dip_db: float = 6.0
    """A flux peak dropped as no note of its own (no level rise, no new partial) is still a new
    note at the pitch that rose most there (:func:`chord_pitches`) when that pitch was heard
    before and its own fundamental, in the short (46 ms) spectrogram, dipped this far (dB) at the
    onset and rose again (:func:`replucked_under_others`): a string still ringing, stopped by the
    plectrum and plucked again, under another note sounding louder since
    (:func:`stopped_and_plucked_again` hears this only when the ringing note is the last one
    heard). 0: off. Session 30, chosen on development data only: guzheng renders of the
    plugin's own sound model (a pluck's contact damps its ringing string 50 ms before the new
    tone, as in its robot's takes), seeds 1000-1019, a string plucked loud, another, then the
    first again at 0.7-2.7 mm: soft re-plucks heard 28 -> 47 of 107, every note 198 -> 218 of
    300, extra notes 19 -> 19; 4 dB (rise 2) heard 51 but added a note to the dev fixture
    flute_110bpm_dev; at 6 dB no dev fixture changes."""
    string_repluck_rise_db: float = 3.0
    """... and rose again at least this much (dB) from that dip within ``attack_window_s``."""
    repluck_decayed_db: float = 6.0
    """... the level at the onset lies at least this far under the last note's attack peak
    (a decayed string, not a sustained blown or bowed note: on dev the re-plucks 8.7-25 dB,
    flute's flux peaks at a held note 0.9-2.8 dB), ..."""
    repluck_falling_db: float = 2.5
    """... it fell at least this much over the 6 frames (70 ms) before the onset, ..."""
    repluck_stop_db: float = 6.0
    """... and it falls at least this much more from the frame before the onset within
    ``attack_window_s`` after it (no new sound louder than the old: on dev the re-plucks fall
    6.1-13 dB, about as fast as the string decayed before; the flux peak is the only sign of
    the new pluck)."""
    backtrack_s: float = 0.05
    """An onset moves back at most this far, to where the level starts rising."""
    attack_short_s: float = 0.006
    """Length (s) of the short windows on which a detected onset is placed within its frames
    (:func:`attack_time`): the backtracking stops at a minimum of the level's 1024-sample
    centred RMS frames, which lies about half a window (23 ms) before a sudden attack. 0 leaves
    every onset on its frame. On from session 30 (dev split, median signed onset error: koto
    -24.5 -> +2.3 ms, marimba -24.8 -> +1.7, piano -21.9 -> +1.5, xylophone -24.8 -> +1.4, flute
    -4.5 -> +1.9, violin -3.9 -> +1.4; F1 unchanged)."""
    attack_step_db: float = 8.0
    """... only where the level steps up this much from one short window to the next (a sudden
    attack: struck or plucked). A bowed or blown note's swell steps less, and there the frame is
    kept (dev split, session 30: of the 48 flute and violin onsets stepping less, 39 would have
    been placed more than 3 ms further from the truth, 27 ms late in the median; of the 143
    onsets of every instrument stepping 8 dB or more, 139 came more than 3 ms closer, 2 went
    further)."""
    noise_jump_db: float = 3.0
    """An onset after which the level rises less than this within 35 ms is a noise, not an attack,
    when a real attack follows within ``attack_window_s``."""
    floor_db: float = 45.0
    """Sound this far below the loudest attack is not a note."""
    noise_floor_margin_db: float = 3.0
    """A sound from the file's start whose level never rises this far above the recording's noise
    floor (:func:`noise_floor_db`) is not a note: a microphone's hiss and hum coming on with the
    recording (the guzheng's takes: a hum heard as G#2 at -46.8 dBFS, 0.00 s)."""
    noise_below_loudest_db: float = 20.0
    """... and only when it lies at least this far below the recording's loudest sound: a
    recording that is one steady note from its first sample has no quieter stretch to be its
    noise floor, and that note is not its own hum. A stated margin: the hum of the guzheng's ten
    takes of session 27 lies 30.6-33.8 dB under their loudest 100 ms (RMS)."""
    settle_s: float = 0.1
    """A pitch change without an attack must hold this long, and come this long after the last
    attack (pitch scoops at a note's start are not notes)."""
    legato_range_db: float = 35.0
    """A pitch change without an attack starts a new note only this close to the attack level."""
    legato_backtrack_s: float = 0.3
    """Such a note is placed at the level minimum up to this long before its pitch is heard."""
    legato_rise_db: float = 3.0
    """... and only if that pitch's partials rose this much before it is heard (else it is an
    older note still ringing, heard again as the louder one fades: a guzheng string nobody
    damped)."""
    legato_own_rise: bool = True
    """Measure that rise on the partials of the semitone pYIN changed to that the note before
    does not share (:func:`legato_rise_level`), not on all of the first three partials of
    pYIN's fractional pitch (which fall with the louder note fading: a soft violin note a
    semitone or a fourth above a louder one is dropped). Where the note before is a partial 2-6
    of the new semitone (pYIN's subharmonic), the rise is measured as without it. On from session
    17 (with ``legato_own_begin`` and ``legato_own_below_db``; development renders, 594 files,
    README): violin 0.9481 -> 0.9566, flute 0.9680 -> 0.9704, piano +0.0009, marimba +0.0004, koto
    and xylophone unchanged. Session 16 (s16hear2) had it off: without ``legato_own_below_db``
    marimba fell 0.9918 -> 0.9914 (one extra 64 in a ringing 63)."""
    legato_own_below_db: float = 15.0
    """With ``legato_own_rise``: a pitch change is a new note only if the new semitone's own
    partials, settled (the highest within ``settle_s`` of when its pitch is heard), are at most
    this far below the own partials of the note heard before, at that frame
    (:func:`legato_leak_of_old_note`). Further below, what pYIN heard is the old note's leak
    into the next semitone: a struck marimba 63 that pYIN hears sharp (63.5-63.8) as it decays,
    whose 64 band holds only the 63's skirt, 25 dB under it, rippling 10 dB (designed on the
    development renders, session 17: the true legato notes the rise lets through lie at most
    6.6 dB under the note before them)."""
    legato_own_begin: bool = True
    """Place such a note's start (``legato_onset_db``) on the partials of the semitone pYIN
    changed to, not of pYIN's fractional pitch (which, between the two notes, follows the old
    one down). On from session 17 (see ``legato_own_rise``)."""
    legato_after_old_peak: bool = True
    """With ``legato_own_begin``: a legato note a semitone from the note heard before starts no
    earlier than the frame where that note's own partials (those the new one does not share)
    peak within the start search window, where that note is the louder and the new one has not
    yet risen there (:func:`after_old_notes_peak`). The new semitone's band holds the louder
    note's skirt until it gives way, so its "last ``legato_onset_db`` below" point, or its last
    minimum, can lie before that: a soft violin note a semitone above a louder one was placed
    0.14-0.15 s early (development renders, session 18; README)."""
    legato_onset_db: float = 20.0
    """A legato note begins where its own partials were last this far below their settled level
    (the highest within ``settle_s`` of when its pitch is heard; else, if they never were, at
    their last minimum before it)."""
    swell_s: float = 0.2
    """How far before its heard onset a note may have begun swelling (:func:`swell_start`)."""
    swell_step_db: float = 3.0
    """... and back from where its partials were ``legato_onset_db`` below their peak to where
    the swell began: along the frames before in which they still rose this much per frame (a
    soft flute attack rises 45 dB in 70 ms and crosses that mark 50 ms after it began) ..."""
    swell_min_s: float = 0.02
    """... if that rise lasted at least this long (two frames: a pluck's one-frame dip, the
    plectrum damping a string before it sounds, is not a swell). Development renders: flute
    notes heard over 40 ms late 22 -> 12 of 309, violin 4 -> 4."""
    rise_margin_db: float = 6.0
    """A pitch other than pYIN's is taken if its partials rose this much more at the attack."""
    new_partial_db: float = 3.5
    """... and is no note at all unless its pitch's fundamental rises this much (3.5, not the 4
    tuned on the fixtures: a soft re-pluck of a guzheng string still ringing rises 3.5-4 dB;
    on the fixtures this costs one flute note)."""
    masked_rise_db: float = 6.0
    """An onset whose level rises less than this is a note masked by one still ringing."""
    faint_masked_db: float = 36.0
    """A masked note whose own loudness (:func:`note_loudness_db`) is more than this below the
    sound's level at its attack is the louder note's leak into a neighbouring pitch's partials (its
    vibrato), not a note (session 10: every masked note of the development renders was within
    32 dB; six flute extras were 41-64 dB below). Chosen on development renders, frozen, then the
    test split scored once: it lost one real violin note 36.0 dB below (violin 0.913 -> 0.889) and
    gained nothing there. Kept: the choice is the development sets' (six files better, none worse,
    fresh seeds 133-140 unchanged); moving the line after seeing the test note would tune on it."""
    chord_salience: float = 0.5
    """A second pitch starting with a note makes it a chord if its harmonic salience is at least
    this fraction of the first's."""
    between_semitones: float = 0.3
    """A note whose median pYIN pitch lies this far (semitones) from the nearest MIDI number is
    the neighbour whose fundamental rose more at the attack (pYIN hears a ringing note's mixture)."""
    slow_attack_s: float = 0.25
    """A note that swells (bowed, blown) may take this long after its onset for its fundamental to
    rise ``new_partial_db`` (its level is hidden under the last note's release before)."""
    missing_fundamental_db: float = 40.0
    """A heard pitch whose fundamental is this far below its octave's at the attack is the octave
    (:func:`pitch_with_its_fundamental`); a low piano string's fundamental is 10-20 dB weaker
    than its second partial, pYIN's period doubling leaves 50 dB or more (at 25 dB a koto note
    of the development renders is lost)."""
    neighbour_fundamental_db: float = 12.0
    """A heard pitch whose semitone neighbour's fundamental is this much stronger at the attack is
    that neighbour (8-12 dB hear the same development renders; at 5 dB a Steinway note is lost,
    at 16 some xylophone notes stay a semitone off)."""
    subharmonic_db: float = 25.0
    """A heard pitch whose partials 1-3 are all this far below the strongest of its partials 4-8
    at the attack is the common subharmonic of two notes (:func:`dyad_note_heard_as_subharmonic`;
    the guzheng's takes: F#4 over D4 and D5 over A4 heard as D2, a koto D6 heard as D3). No
    development render changes."""
    salience_octaves: bool = True
    """Rename a heard pitch to the pitch of most harmonic salience in the spectrum that rose at
    the attack, when that one lies an octave, a twelfth, two octaves or two octaves and a major
    third above the heard pitch (:func:`relative_with_most_salience`): pYIN heard a subharmonic.
    On from session 13: pYIN names high koto notes, whose 2nd partial is 7-11 dB above the
    fundamental in this soundfont, at a subharmonic (an 83 heard as 64 or 71). Renaming down as
    well (pYIN hearing a partial) cost a pp flute and a pp violin note of the development
    renders and fixed none. Development renders (fixture dev split + seeds 101-116, 51 per
    instrument), mean F1: koto 0.960 -> 0.977 (8 files better), marimba 0.991 -> 0.994, violin
    0.950 -> 0.952, piano, xylophone a file better each, no file worse, no true note lost;
    Steinway m1-m3 and the real xylophone recordings unchanged; checked after on seeds 141-148
    (144 files): 8 better, none worse (README)."""
    newest_swell_db: float = 0.0
    """In :func:`newest_pitch`: keep pYIN's pitch where its fundamental rose this many dB from
    ``swell_s`` before the onset to the attack peak (a blown note whose slow attack began before
    the flux peak, so it barely rose across it while its octave did). 0 = off (the default;
    session 19, not kept)."""
    salience_own_partials_db: float = 0.0
    """With :attr:`salience_octaves`, where the most salient pitch lies an octave above pYIN's:
    keep pYIN's pitch if the strongest of its odd partials (1, 3, 5, 7: none is a partial of the
    octave) rose to within this many dB of the strongest even one at the attack
    (:func:`own_partials_heard_db`): the note has partials of its own, so pYIN heard no
    subharmonic (a bowed G3 or blown C#4 whose 2nd partial is the strongest is no G4 or C#5).
    Only the octave: for a twelfth or more, pYIN's other partials include those of the pitches
    between (and of louder notes near them: two right koto renames of the development renders
    have them within 3 dB). 0 turns the check off (session 18's hearing)."""
    reattack_flux_db: float = 0.0
    """dB; 0 or less turns this off (the default). An onset is heard inside a heard note where
    one pitch's own harmonic flux (:func:`harmonic_flux_db`: the mean over its partials 1-10 of
    each partial's rise in dB, in the 46 ms window, over its highest in the 3 frames before)
    reaches this much, at least ``attack_window_s`` after the note's onset
    (:func:`flux_onsets`): all that pitch's partials rose at once, as at an attack, though the
    mixture's level and flux need not (a soft note under a louder one's release). The pitch is
    the note's own (played again) or any other semitone, over its partials the note does not
    share (a soft note at another pitch); the note begun there has the pitch that
    :func:`flux_onsets` names (as a legato note, it is neither joined to the last one nor moved
    back along a swell). Inside held notes of the
    development renders a note's own flux stays under 2.8 dB (flute, violin, koto; 3527 notes)
    and 3.6 dB (xylophone; marimba 2.2, piano 1.7); the flux of pitches 1, 2 and 5 semitones
    from it under 4 dB but 2 times in 9087 (flute, violin, koto). Session 20, at 5 dB, not
    kept: the dev renders' 594 files, mean F1 0.9797 -> 0.9734 (10 notes found, 128 extras, 86
    of them violin, most at pitches unrelated to the note: a few high partials of some other
    semitone rise 5 dB in a vibrato); Steinway m3 0.923 -> 0.774 (README)."""
    chord_common_fundamental: bool = True
    """Where the spectrum that rose at an attack names two or more pitches (a chord) that are all
    partials 2-6 of one pitch whose own low partials rose (:func:`common_fundamental`), the note
    is that pitch, not the chord's top voice: a note whose fundamental a semitone neighbour
    still ringing masks (koto, 160 BPM: an F4 under a ringing E4 heard as A6, its 5th partial;
    session 15's dev diagnosis, s15koto class 3). False restores session 15's hearing.
    Development renders (fixture dev split + seeds 101-116, 141-148, 161-168; 99 files per
    instrument), main f3f4641 -> on: koto 0.9705 -> 0.9745, flute 0.9676 -> 0.9680, 5 files
    better, none worse; Steinway m1-m3, the real xylophone recordings and the chords unchanged
    (README, session 16)."""
    own_loudness: bool = True
    """Hear a note's loudness from its own partials (:func:`note_loudness_db`), not the whole
    mixture's RMS, which notes still ringing raise (a soft note over a loud ringing string is
    heard as loud). On from session 9c. Spearman of heard loudness against MIDI velocity,
    mixture -> own: development renders dev / xdev 101-108 / xdev2 109-116, piano 0.85 -> 0.93 /
    0.94 -> 0.93 / 0.94 -> 0.92, violin 0.91 -> 0.96 / 0.91 -> 0.93 / 0.92 -> 0.93, koto, marimba
    and flute higher or equal, xylophone 0.99 -> 0.98; note F1 unchanged everywhere. The
    guzheng's audio model, two development melodies with knocks (ground-truth velocities, 20
    renders): 0.76 -> 0.98. But the guzheng's 15 logged robot takes (against the score, whose
    loudness the robot planned by its own dBA percept, not against what it played): mean
    0.666 -> 0.577."""
    rejoin_rise_db: float = 6.0
    """Two same-pitch segments are joined unless the level rises this much at the second."""
    stale_rise_db: float = 0.3
    """A sound heard at the pitch of a note still sounding, whose partials 1-3 rose less than this
    at its attack and whose harmonics did not rise (``knock_harmonic_db``), is not a new note: the
    attack was another sound (a knock) over the ringing one. On the development fixtures no
    note is both (the nearest: a koto note, 0.5 dB with harmonics 0.8 dB); on the guzheng's
    performances 21 of 25 such extra notes are."""
    knock_decay_s: float = 0.25
    """How long after its attack peak a note's fundamental is followed to tell a knock (below)."""
    knock_decay_db: float = 15.0
    """A sound is a knock of the room, not a note, if its fundamental falls this much more
    within ``knock_decay_s`` of its attack peak than the recording's median heard sound does
    (a melody is one instrument: a knock dies much faster than its notes) ..."""
    knock_harmonic_db: float = 6.0
    """... and none of its harmonics 2-4 rose at the attack this much more than the spectrum
    half-way between them did (a decaying sinusoid in a click). On the development fixtures no
    note is both; on the guzheng's performances (verify runs of its own melody, room knocks
    0.3/s) most knocks are (their pitch falls 14-54 dB in 0.25 s, a string's 2 dB)."""
    fast_knock_decay_db: float = 30.0
    """A sound whose fundamental falls this much more than the median (twice ``knock_decay_db``)
    is a knock even with harmonics up to ``fast_knock_harmonic_db``: the room's burst of noise
    over strings still ringing lifts its harmonic bands a little (6-8 dB on the guzheng's
    performances, decays 38-46 dB), a note's harmonics rise far more."""
    fast_knock_harmonic_db: float = 12.0
    """See ``fast_knock_decay_db``."""
    knock_tone_db: float = 26.0
    """See ``knock_tone``: how far (dB) the tone's own band must stand above the heard pitch's
    fundamental at the attack peak, i.e. the heard pitch holds nothing of its own. The guzheng
    koto take's knock: 32.8 dB; the development violin notes whose second harmonic rose alone
    (xdev2, xdev3): 8.3-20.7 dB; the line is midway."""
    faint_onset_threshold: float = 0.015
    """Prominence (same scale as ``onset_threshold``) of the flux peaks searched for a soft note
    under a louder one's release (:func:`soft_onsets_under_release`); 0 searches none. From
    session 14 on: the weak onsets' (``weak_onset_threshold``), which then are not detected
    twice. A pp violin or flute note right after an ff one has a weak flux peak, but it rises
    too slowly for :func:`confirmed_weak_onsets` (10 dB within 4 frames), and pYIN hears its
    pitch late or never, so neither the weak onsets nor the legato path found it. Development
    renders (fixture dev split + seeds 101-116, 51 files per instrument), main 2ead7be -> on:
    flute 0.968 -> 0.974, violin 0.952 -> 0.956, koto 0.977 -> 0.978 (11 files better, none
    worse); seeds 141-148: 5 better, none worse; Steinway m1-m3, the real xylophone recordings
    and the chords unchanged (README, session 14). A soft onset only adds a note the hearing
    without it missed (none at its pitch within ``attack_window_s``): added where a legato note
    was heard, it moved or lost that note (two files of seeds 141-148).
    History: session 11 tried 0.002 (faint peaks far below the weak ones), chosen on development
    renders (flute and violin 4 files better, none worse) and scored the test split once with it
    (frozen at 232bb75): flute 0.936 -> 0.958, piano 0.957 -> 0.936, the others unchanged. It
    stayed off because it heard extra notes in the real xylophone recordings' ``dev/`` set
    (amp045_013, amp08_05; mean F1 over all 9 recordings 0.889 -> 0.778)."""
    soft_onset_rise_db: float = 20.0
    """... kept where a new pitch's fundamental rises this much within ``attack_window_s``
    (the soft notes found on the development renders rose 24-42 dB)."""
    knock_tone: bool = True
    """Tell a knock also at the tone that rose at its attack, where the spectrum that rose names
    one pitch (:func:`chord_pitches`) that is not the pitch heard, whose partials 1-3 rose
    ``new_partial_db`` and which stands ``knock_tone_db`` above the heard pitch's fundamental. A
    pure knock (a sine with no partials) is often heard an octave under its tone, which then lies
    in the heard pitch's second-harmonic band, where the knock rules above read it as harmonics.
    The sound is a knock if both the heard pitch and that tone died ``knock_decay_db`` faster
    than the median and the tone had no harmonics of its own (``knock_harmonic_db``). Asking
    the decay of the tone alone, or no ``knock_tone_db``, cost 3 violin notes of xdev2 and 4 of
    xdev3 (a weak fundamental, its second harmonic rising alone and dying with the note)."""


PitchTracker = Callable[[np.ndarray, int, int, "HearingSettings"], tuple[np.ndarray, np.ndarray]]
"""``(y, sr, hop, settings) -> (f0_hz, voiced)``: per frame (centred, ``hop`` samples apart), the
fundamental in Hz and whether the frame is voiced."""


def pyin_pitch(y: np.ndarray, sr: int, hop: int, s: "HearingSettings"
               ) -> tuple[np.ndarray, np.ndarray]:
    """The default :data:`PitchTracker`: pYIN (46 ms frames at 22.05 kHz) as librosa computes
    it, bit for bit, in a fraction of its time (:func:`musician.pyin.pyin`)."""
    from musician.pyin import pyin

    f0, voiced, _ = pyin(y, fmin=s.fmin_hz, fmax=s.fmax_hz, sr=sr, frame_length=1024,
                         hop_length=hop, resolution=s.pitch_resolution, n_thresholds=50)
    return f0, voiced


def compile_kernels() -> None:
    """Compile, and cache on disk, the numba kernels that :func:`transcribe` runs (librosa's, and
    the Viterbi decoder of :mod:`musician.pyin`), by transcribing 1.5 s of two synthetic tones
    (44.1 kHz) in this process.

    Call it once before several worker processes start hearing at the same moment (``musician
    sweep`` does). numba writes a guvectorized kernel's cache as two files, one at a time, so
    processes that compile the same kernel at once can leave a pair from two processes, and
    every later process that loads the pair crashes (numba issue 10128; seen as a segmentation
    fault in librosa's pYIN). Once this process has written the cache, the workers only read
    it. A second call costs the transcription alone (about 0.1 CPU s)."""
    t = np.arange(int(1.5 * 44100)) / 44100.0
    tone = np.where(t < 0.75, np.sin(2 * np.pi * 440.0 * t), np.sin(2 * np.pi * 523.25 * t))
    envelope = np.exp(-3.0 * (t % 0.75))
    transcribe(Audio((0.3 * tone * envelope).astype(np.float32), 44100))


def transcribe(audio: Audio, settings: HearingSettings | None = None,
               pitch_tracker: PitchTracker = pyin_pitch) -> Score:
    """The notes of a monophonic recording: onset, duration, pitch, loudness (dBFS), velocity.

    Raises :class:`~musician.errors.AudioInputError` for audio too short to analyse.
    """
    import librosa

    s = settings or HearingSettings()
    y = np.asarray(audio.samples, np.float32)
    if audio.sample_rate != ANALYSIS_RATE_HZ:
        y = librosa.resample(y, orig_sr=audio.sample_rate, target_sr=ANALYSIS_RATE_HZ)
    sr = ANALYSIS_RATE_HZ
    hop = max(1, int(round(s.hop_s * sr)))
    shortest = max(4 * hop + 1024, LONG_WINDOW)
    if len(y) < shortest:
        raise AudioInputError(f"audio of {len(audio.samples)} samples ({audio.duration_s:.3g} s) "
                              "is too short to hear",
                              hint=f"give at least {math.ceil(100 * shortest / sr) / 100:g} s of "
                                   "sound")
    if audio.sample_rate != ANALYSIS_RATE_HZ and above_analysis_band(audio.samples, y):
        raise AudioInputError(f"the recording's sound lies above {sr / 2000:g} kHz, where the "
                              "hearing does not listen",
                              hint="give a recording of notes in the audible range")
    y = without_dc_offset(y, sr)
    if below_analysis_band(y, sr, s.fmin_hz):
        log.warning("most of the recording's sound lies below %g Hz, the lowest pitch the hearing "
                    "names (a hum, or notes under %s): what is heard there may be named an octave "
                    "or a fifth off", s.fmin_hz, note_name(int(math.ceil(hz_to_midi(s.fmin_hz)))))
    length_s = len(y) / sr
    rms = frame_rms(y, hop)
    lead = lead_in_samples(rms, hop)
    if lead:
        y = np.concatenate([np.zeros(lead, np.float32), y])
        rms = frame_rms(y, hop)
    f0, voiced = pitch_tracker(y, sr, hop, s)
    level_db = 20.0 * np.log10(np.maximum(rms, 1e-6))
    flux = onset_envelope(y, sr, hop)  # (one flux for every threshold below)
    onsets = detect_onsets(y, sr, hop, s, envelope=flux, rms=rms)
    n = min(len(f0), len(level_db))
    midi = np.full(n, np.nan)
    good = voiced[:n] & np.isfinite(f0[:n])
    midi[good] = 69.0 + 12.0 * np.log2(f0[:n][good] / 440.0)
    S = np.abs(librosa.stft(y, n_fft=LONG_WINDOW, hop_length=hop))[:, :n]
    spectrum = (S, librosa.fft_frequencies(sr=sr, n_fft=LONG_WINDOW))
    weak = detect_onsets(y, sr, hop, s, s.weak_onset_threshold, envelope=flux, rms=rms)
    confirmed, struck = confirmed_weak_onsets(weak, onsets, midi, spectrum, hop / sr, s, level_db[:n])
    onsets = np.union1d(onsets, confirmed)
    soft: list[tuple[int, int]] = []
    if s.faint_onset_threshold > 0:
        faint = weak if s.faint_onset_threshold == s.weak_onset_threshold else \
            detect_onsets(y, sr, hop, s, s.faint_onset_threshold, envelope=flux, rms=rms)
        soft = soft_onsets_under_release(faint, onsets, midi, spectrum, hop / sr, s)
    short = (np.abs(librosa.stft(y, n_fft=1024, hop_length=hop))[:, :n],
             librosa.fft_frequencies(sr=sr, n_fft=1024))
    notes = segment_notes(onsets, midi, level_db[:n], hop / sr, s, spectrum, short, frozenset(struck))
    # a soft onset only adds a note the hearing without it missed: none at its pitch began
    # within an attack window of it (a legato note, found by pYIN's pitch change, is no onset)
    missed = [frame for frame, pitch in soft
              if not any(note.pitch == pitch and abs(note.onset_s - frame * hop / sr) <= s.attack_window_s
                         for note in notes)]
    if missed:
        notes = segment_notes(np.union1d(onsets, missed), midi, level_db[:n], hop / sr, s,
                              spectrum, short, frozenset(struck))
    if s.reattack_flux_db > 0:
        heard_onsets = np.union1d(onsets, np.asarray(missed, int))
        named = flux_onsets(notes, short, heard_onsets, hop / sr, s)
        if named:
            notes = segment_notes(heard_onsets, midi, level_db[:n], hop / sr, s, spectrum, short,
                                  frozenset(struck), named)
    if s.partial_echo_rise_db > 0:
        notes = without_partial_echoes(notes, spectrum, hop / sr, s)
    if s.attack_short_s > 0:
        notes = at_attack_times(notes, y, sr, hop, {int(f) for f in onsets}, s)
    if lead:
        notes = [replace(n, onset_s=max(0.0, n.onset_s - lead / sr),
                         duration_s=max(0.0, n.duration_s - max(0.0, lead / sr - n.onset_s)))
                 for n in notes]
    return Score(tuple(ended_within(notes, length_s)))


BEGUN_WITHIN_DB = 6.0
"""A recording whose first RMS frame (1024 samples centred on sample 0) is at most this far (dB)
under its loudest frame begins at about its loudest, inside a note (:func:`lead_in_samples`): the first frame, centred on
sample 0, is half padding and reads 3 dB under a steady sound. Piano renders cut at a note's
attack read 4.9-5.3 dB under, a square wave from sample 0 3.0; excerpts cut inside a softer
sound, whose loudest attack comes later and sets the onset threshold as usual, 8-18 dB
(``tests/fixtures/hearing_excerpts``: a ringing guzheng note 4.0, violin and koto excerpts
8.0-17.9)."""


def lead_in_samples(rms: np.ndarray, hop: int, within_db: float = BEGUN_WITHIN_DB) -> int:
    """How many samples of silence to hear before a recording whose RMS frames (:func:`frame_rms`,
    ``hop`` samples apart) are ``rms``: a whole number of frames, at least :data:`LONG_WINDOW`;
    none unless the recording begins at about its loudest, its first frame within ``within_db``
    of its loudest. Then its first note has no attack to hear,
    and the onset detector, which keeps flux peaks above a share of the largest, held that
    note's window filling up for the largest peak: in a piano C3 cut at its attack and followed
    by a D3, every ripple passed, the D3 was judged one more and lost, or named an A#5."""
    if len(rms) == 0 or rms.max() <= 0.0:
        return 0
    if 20.0 * np.log10(max(float(rms[0]), 1e-12) / float(rms.max())) < -within_db:
        return 0
    return hop * int(math.ceil(LONG_WINDOW / hop))


def ended_within(notes: list[NoteEvent], length_s: float) -> list[NoteEvent]:
    """``notes`` with any that ran past the recording's end (``length_s``, s: the last frame's
    centred window reaches half a window beyond it) ending there."""
    ended = [replace(n, duration_s=max(0.0, length_s - n.onset_s))
             if n.onset_s + n.duration_s > length_s else n for n in notes]
    return [n for n in ended if n.onset_s < length_s]


def at_attack_times(notes: list[NoteEvent], y: np.ndarray, sr: int, hop: int,
                    onsets: set[int], s: HearingSettings) -> list[NoteEvent]:
    """``notes`` with each one that begins at a detected onset frame (``onsets``: the onset
    detector's backtracked frames, ``hop`` samples apart in ``y`` at ``sr`` Hz) moved on to
    its :func:`attack_time` where it has one, its end kept. Only the times reported move:
    every analysis before works on the frames."""
    moved = []
    for note in notes:
        frame = int(round(note.onset_s * sr / hop))
        at = attack_time(y, sr, hop, frame, s) if frame in onsets else None
        if at is None or at <= note.onset_s:
            moved.append(note)
            continue
        end = note.onset_s + note.duration_s
        moved.append(replace(note, onset_s=at, duration_s=max(end - at, 0.0)))
    return moved


def attack_time(y: np.ndarray, sr: int, hop: int, frame: int, s: HearingSettings) -> float | None:
    """Where, in seconds, a sudden attack at onset ``frame`` (backtracked to a minimum of the
    1024-sample centred RMS frames, :func:`frame_rms`) begins: the sample, from that frame's
    centre to the trailing edge of the window two frames on (the sound entering there made the
    next frames louder), at which the level of the ``s.attack_short_s`` window after it steps
    highest above the level of the one before, if that step is ``s.attack_step_db`` or more;
    else ``None`` (no sudden attack: a swell, or a note under a louder one)."""
    w = max(1, int(round(s.attack_short_s * sr)))
    lo = frame * hop
    hi = min(len(y) - w, lo + 2 * hop + FRAME_RMS_WINDOW // 2)
    if lo < w or hi <= lo:
        return None
    power = np.concatenate(([0.0], np.cumsum(np.square(y[lo - w:hi + w], dtype=np.float64))))
    level = 10.0 * np.log10((power[w:] - power[:-w]) / w + 1e-10)  # windows from lo - w + k
    step = level[w:w + hi - lo + 1] - level[:hi - lo + 1]  # after minus before, at lo..hi
    k = int(np.argmax(step))
    return (lo + k) / sr if step[k] >= s.attack_step_db else None


DC_OFFSET_FULL_SCALE = 1e-3
"""A recording whose mean (its offset, full scale 1) lies beyond this (-60 dBFS) is high-passed
at :data:`DC_HIGH_PASS_HZ` before it is heard (:func:`without_dc_offset`)."""
DC_HIGH_PASS_HZ = 20.0
"""Corner (Hz) of the 2nd-order Butterworth high-pass, run forwards and backwards (no phase
shift), that takes an offset off: below every pitch the hearing names (60 Hz)."""
BELOW_BAND_HELD_DB = 20.0
"""A recording whose power above the hearing's lowest pitch is this much (dB) or more under its
power below it holds its sound below the analysed band (:func:`below_analysis_band`). A pure
50 Hz tone leaks 29 dB under into the band above 60 Hz (Welch, Hann window; 27.5 Hz: 39 dB),
a 60 Hz one lies 2.6 dB under; a note of C2 (65 Hz) or above, or one whose harmonics carry it,
holds most of its power above; notes 20-26 dB under a pure 50 Hz hum hold 27 dB under."""


def without_dc_offset(y: np.ndarray, sr: int) -> np.ndarray:
    """``y`` (at ``sr`` Hz) high-passed at :data:`DC_HIGH_PASS_HZ` where its mean exceeds
    :data:`DC_OFFSET_FULL_SCALE`: an offset is inaudible, but it dominates the RMS level from
    which attacks are heard (an A4 on a 0.3 offset was heard as no note). A filter, not the
    mean taken off: an offset that comes and goes, or a lopsided wave, would leave a constant in
    the silence that holds notes open. Smaller offsets leave ``y`` as it is."""
    offset = float(np.mean(y, dtype=np.float64)) if len(y) else 0.0
    if abs(offset) <= DC_OFFSET_FULL_SCALE:
        return y
    from scipy.signal import butter, sosfiltfilt

    sos = butter(2, DC_HIGH_PASS_HZ, "highpass", fs=sr, output="sos")
    return sosfiltfilt(sos, y.astype(np.float64)).astype(np.float32)


def below_analysis_band(y: np.ndarray, sr: int, fmin_hz: float,
                        held_db: float = BELOW_BAND_HELD_DB) -> bool:
    """Whether nearly all of the sound of ``y`` (at ``sr`` Hz; its offset removed) lies below
    ``fmin_hz``: its power (Welch's estimate, 8192-sample segments) above that frequency is
    ``held_db`` or more under its power below. pYIN names no pitch down there, and the spectrum's
    rules name such a tone a fifth or an octave off (27.5 Hz heard as F2, 50 Hz as A#1):
    :func:`transcribe` warns. It does not refuse: notes 20-26 dB under a mains hum are heard."""
    from scipy.signal import welch

    freqs, power = welch(y, fs=sr, nperseg=min(8192, len(y)))
    below = float(power[freqs < fmin_hz].sum())
    above = float(power[freqs >= fmin_hz].sum())
    return below > 0.0 and above < below * 10.0 ** (-held_db / 10.0)


def above_analysis_band(original: np.ndarray, analysed: np.ndarray,
                        lost_db: float = ABOVE_BAND_LOST_DB) -> bool:
    """Whether resampling to :data:`ANALYSIS_RATE_HZ` took all but ``lost_db`` (dB of RMS) of a
    recording's sound: what it holds lies above the analysed band (a 20 kHz tone), and what is
    left is the resampler's remains, not notes."""
    def rms(y: np.ndarray) -> float:  # no squared copy: a 10-minute recording is 26 M samples
        return float(np.linalg.norm(y)) / np.sqrt(y.size) if y.size else 0.0

    before = rms(np.asarray(original))
    return before > 0.0 and rms(np.asarray(analysed)) < before * 10.0 ** (-lost_db / 20.0)


def partial_rises_db(short: tuple[np.ndarray, np.ndarray], pitch: float,
                     n_partials: int = 10, range_db: float = 50.0) -> dict[int, np.ndarray]:
    """Harmonic number -> per frame of the magnitude spectrogram ``short`` ``(S, freqs_hz)``,
    how far (dB) that harmonic of MIDI ``pitch`` (:func:`partials_db`, floored ``range_db``
    under the spectrogram's loudest bin) rose over its highest in the 3 frames before: rises
    only (a fall counts 0), 0 over the first 3 frames. Harmonics 1..``n_partials`` below 90 %
    of the top frequency."""
    S, freqs = short
    floor = 20.0 * np.log10(max(float(S.max()), 1e-6)) - range_db
    f0 = midi_to_hz(pitch)
    rises: dict[int, np.ndarray] = {}
    for k in range(1, n_partials + 1):
        if k * f0 >= 0.9 * freqs[-1]:
            break
        level = np.maximum(partials_db(short, pitch, 1, k), floor)
        before = np.full_like(level, -np.inf)
        for lag in (1, 2, 3):
            before[lag:] = np.maximum(before[lag:], level[:-lag])
        rise = np.maximum(0.0, level - before)
        rise[:3] = 0.0
        rises[k] = rise
    return rises


def harmonic_flux_db(rises: dict[int, np.ndarray], pitch: float, other: float | None = None
                     ) -> np.ndarray | None:
    """Per frame, the mean over the harmonics of MIDI ``pitch`` in ``rises``
    (:func:`partial_rises_db`) of their rise in dB, less those within a quarter tone of a
    harmonic of MIDI ``other`` (a note sounding: the new pitch's own partials). A note's attack
    lifts all its partials at once; a held note's partials move one by one. None where no
    harmonic is left."""
    used = []
    for k, rise in rises.items():
        if other is not None:
            ratio = k * midi_to_hz(pitch) / midi_to_hz(other)
            j = max(1, int(round(ratio)))
            if abs(12.0 * np.log2(ratio / j)) < 0.5:
                continue
        used.append(rise)
    return np.mean(used, axis=0) if used else None


def flux_onsets(notes: list[NoteEvent], short: tuple[np.ndarray, np.ndarray],
                onsets: np.ndarray, frame_s: float, s: HearingSettings) -> dict[int, int]:
    """Onsets that the mixture's flux missed, heard in one pitch's own partials: frames (of
    ``frame_s`` s, the 46 ms spectrogram ``short``) inside heard ``notes`` at which the
    :func:`harmonic_flux_db` of the note's own pitch, or of another semitone between
    ``s.fmin_hz`` and ``s.fmax_hz`` over its partials that are not the note's, reaches
    ``s.reattack_flux_db``. Only from ``s.attack_window_s`` after the note's onset (its own
    attack) to ``s.min_note_s`` before its end, at least ``s.min_note_s`` from every frame in
    ``onsets`` and from each other (the highest flux first). Returns frame -> MIDI pitch: of
    the semitones whose harmonic sum of rises there (each harmonic k's rise in dB weighted 1/k,
    all harmonics) is at least 3/4 of the highest, the lowest (all partials of the new pitch
    and of its harmonics rose; of its subharmonic only the even ones: 0.39 of its sum)."""
    attack = max(1, int(round(s.attack_window_s / frame_s)))
    min_frames = max(2, int(round(s.min_note_s / frame_s)))
    n = short[0].shape[1]
    semitones = range(int(np.ceil(hz_to_midi(s.fmin_hz))), int(np.floor(hz_to_midi(s.fmax_hz))) + 1)
    rises: dict[int, dict[int, np.ndarray]] = {}
    sums: dict[int, np.ndarray] = {}

    def rises_of(q: int) -> dict[int, np.ndarray]:
        if q not in rises:
            rises[q] = partial_rises_db(short, q)
        return rises[q]

    def harmonic_sum(q: int) -> np.ndarray:
        if q not in sums:
            sums[q] = sum((rise / k for k, rise in rises_of(q).items()), np.zeros(n))
        return sums[q]

    named: dict[int, int] = {}
    for note in notes:
        first = int(round(note.onset_s / frame_s)) + attack
        last = min(n, int(round((note.onset_s + note.duration_s) / frame_s)) - min_frames)
        if last <= first:
            continue
        pitches, fluxes = [], []
        for q in set(semitones) | {note.pitch}:
            flux = harmonic_flux_db(rises_of(q), q, None if q == note.pitch else note.pitch)
            if flux is not None:
                pitches.append(q)
                fluxes.append(flux[first:last])
        if not pitches:
            continue
        table = np.stack(fluxes)  # pitch x frame
        highest = table.max(axis=0)
        for i in np.argsort(-highest):
            if highest[i] < s.reattack_flux_db:
                break
            frame = first + int(i)
            if (len(onsets) and np.min(np.abs(onsets - frame)) < min_frames) or \
                    any(abs(frame - other) < min_frames for other in named):
                continue
            salience = {q: float(harmonic_sum(q)[frame]) for q in pitches}
            top = max(salience.values())
            pitch = min(q for q, v in salience.items() if v >= 0.75 * top)
            named[frame] = int(pitch)
            log.debug("an onset in the partials of %d at %.3f s", pitch, frame * frame_s)
    return named


def without_partial_echoes(notes: list[NoteEvent], spectrum: tuple[np.ndarray, np.ndarray],
                           frame_s: float, s: HearingSettings) -> list[NoteEvent]:
    """``notes`` less those whose pitch is a partial 2-6 (or as far below: a subharmonic) of a
    note heard up to ``s.partial_echo_s`` before and whose own fundamental, in the magnitude
    spectrogram ``(S, freqs_hz)`` with frames of ``frame_s`` s, rose less than
    ``s.partial_echo_rise_db`` from the 3 frames before its onset to its highest over
    ``s.early_attack_s`` after (:func:`partials_db`)."""
    early = max(4, int(round(s.early_attack_s / frame_s)))
    n = spectrum[0].shape[1]
    kept: list[NoteEvent] = []
    for j, note in enumerate(notes):
        related = any(0 < note.onset_s - other.onset_s <= s.partial_echo_s
                      and abs(note.pitch - other.pitch) in HARMONIC_SEMITONES for other in notes[:j])
        c = int(round(note.onset_s / frame_s))
        if related and 3 <= c < n - 2:
            fundamental = partials_db(spectrum, note.pitch, 1)
            rise = float(fundamental[c + 1:c + 1 + early].max() - fundamental[c - 3:c].mean())
            if rise < s.partial_echo_rise_db:
                continue
        kept.append(note)
    return kept


def onset_envelope(y: np.ndarray, sr: int, hop: int) -> np.ndarray:
    """Per frame (``hop`` samples apart), the mel spectral flux of ``y`` (rate ``sr`` Hz):
    librosa's ``onset_strength`` with lag 1 and a 3-band maximum filter."""
    import librosa

    return librosa.onset.onset_strength(y=y, sr=sr, hop_length=hop, lag=1, max_size=3)


def frame_rms(y: np.ndarray, hop: int) -> np.ndarray:
    """Per frame (``hop`` samples apart, 1024-sample windows), the RMS level of ``y`` (linear)."""
    import librosa

    return librosa.feature.rms(y=y, frame_length=FRAME_RMS_WINDOW, hop_length=hop)[0]


def detect_onsets(y: np.ndarray, sr: int, hop: int, s: HearingSettings,
                  threshold: float | None = None, envelope: np.ndarray | None = None,
                  rms: np.ndarray | None = None) -> np.ndarray:
    """Frame indices of note onsets: peaks of the mel spectral flux (:func:`onset_envelope`),
    at least ``s.min_note_s`` apart, of prominence above ``threshold`` (default
    ``s.onset_threshold``) times the largest peak. ``envelope`` and ``rms`` (:func:`frame_rms`)
    are computed from ``y`` unless given (one recording's, shared by several thresholds)."""
    import librosa
    from scipy.signal import find_peaks

    envelope = onset_envelope(y, sr, hop) if envelope is None else envelope
    if envelope.max() <= 0:
        return np.zeros(0, int)
    distance = max(1, int(round(s.min_note_s * sr / hop)))
    threshold = s.onset_threshold if threshold is None else threshold
    peaks, _ = find_peaks(envelope, prominence=threshold * envelope.max(),
                          distance=distance)
    if s.backtrack_s <= 0 or len(peaks) == 0:
        return peaks.astype(int)
    # An attack is heard where the sound starts to rise, not where it rises fastest.
    rms = frame_rms(y, hop) if rms is None else rms
    early = librosa.onset.onset_backtrack(peaks, rms)
    limit = max(1, int(round(s.backtrack_s * sr / hop)))
    return np.maximum(np.maximum(early, peaks - limit), 0).astype(int)


def soft_onsets_under_release(faint: np.ndarray, onsets: np.ndarray, midi: np.ndarray,
                              spectrum: tuple[np.ndarray, np.ndarray], frame_s: float,
                              s: HearingSettings) -> list[tuple[int, int]]:
    """``(frame, MIDI pitch)`` of faint onsets (flux peaks of prominence ``s.faint_onset_threshold``, frames ``faint``) at
    least ``s.min_note_s`` from every other onset, at which a new pitch's fundamental rises
    ``s.soft_onset_rise_db`` within ``s.attack_window_s`` (from its lowest over that long before):
    a soft note growing under a louder one's release, whose flux the release hides. The new pitch
    is the one that rose most (:func:`chord_pitches`, half an attack window on); it must not be
    the pitch pYIN heard just before, nor one of that pitch's partials 2-6. The note begins
    where its fundamental is half-way up that rise; it is left to the legato path (no onset
    here) where pYIN hears the new pitch (or its octave under) settle, for ``s.settle_s``,
    within ``s.settle_s`` of that frame. (Before session 14: wherever pYIN heard it settle
    before the next onset; but a pp note under an ff release is heard late, after the legato
    path's ``legato_range_db`` or ``legato_backtrack_s``, and then by neither rule.)"""
    min_frames = max(2, int(round(s.min_note_s / frame_s)))
    attack = max(1, int(round(s.attack_window_s / frame_s)))
    early = int(round(s.early_attack_s / frame_s))
    settle = max(min_frames, int(round(s.settle_s / frame_s)))
    n = len(midi)
    found_at = []
    for c in (int(f) for f in faint):
        if c < 3 or c + attack >= n or (len(onsets) and np.min(np.abs(onsets - c)) < min_frames):
            continue
        earlier = onsets[onsets < c]
        if not len(earlier) or c - int(earlier[-1]) < attack:
            continue  # under no release, or within the last note's own attack (its swell)
        # (up to where the long window begins to hear the next onset's attack)
        later = onsets[onsets > c]
        end = min(c + attack, int(later[0]) - early) if len(later) else c + attack
        if end - c < min_frames:
            continue
        before = midi[max(0, c - 4):c]
        before = before[np.isfinite(before)]
        old = int(np.round(np.median(before))) if len(before) else None
        found = chord_pitches(spectrum, c, c + (end - c) // 2, s, max_notes=1)
        if not found:
            continue
        if old is not None and (found[0] == old or found[0] - old in HARMONIC_SEMITONES):
            continue
        fundamental = partials_db(spectrum, found[0], 1)
        lo = max(int(earlier[-1]) + min_frames, c - attack)
        low = lo + int(np.argmin(fundamental[lo:c + 1]))
        high = float(fundamental[c:end].max())
        if high - float(fundamental[low]) < s.soft_onset_rise_db:
            continue
        # the note begins where its fundamental (186 ms window, centred) is half-way up in dB
        mid = 0.5 * (high + float(fundamental[low]))
        begin = low + int(np.argmax(fundamental[low:end] >= mid))
        if np.min(np.abs(onsets - begin)) < attack or begin - int(earlier[-1]) < attack:
            continue  # that is an onset already heard, or the last note's own attack
        until = int(later[0]) if len(later) else n
        heard = np.isin(np.round(midi[begin:until]), (found[0], found[0] - 12))
        if (np.convolve(heard, np.ones(settle), "valid")[:settle + 1] >= settle).any():
            continue  # pYIN hears the new pitch (or its octave under) settle at once: legato
        found_at.append((begin, found[0]))
        log.debug("soft onset under a release at %.3f s (%d)", begin * frame_s, found[0])
    return found_at


def confirmed_weak_onsets(weak: np.ndarray, strong: np.ndarray, midi: np.ndarray,
                          spectrum: tuple[np.ndarray, np.ndarray], frame_s: float,
                          s: HearingSettings, level_db: np.ndarray | None = None
                          ) -> tuple[list[int], list[int]]:
    """Weak onsets (flux peaks too small alone) at which a new pitch starts: its fundamental
    rises by ``s.weak_onset_rise_db`` and it is not the pitch pYIN heard just before. These are
    soft notes under louder ones still ringing. With the per-frame level (dBFS), also those at
    the pitch heard before where the level rises ``s.repeat_rise_db`` (a note played again).
    Returns those frames, and apart those of them confirmed only by a slower rise from a steady
    level (:func:`slow_weak_rise`): notes that did not swell before their flux peak."""
    min_frames = max(2, int(round(s.min_note_s / frame_s)))
    attack = max(1, int(round(s.attack_window_s / frame_s)))
    early = int(round(s.early_attack_s / frame_s))
    n = len(midi)
    confirmed, struck = [], []
    for c in (int(w) for w in weak):
        if c < 3 or c + 4 >= n or (len(strong) and np.min(np.abs(strong - c)) < min_frames):
            continue
        later = strong[strong > c]
        if level_db is not None and len(later) and later[0] - c <= early and \
                level_db[c:later[0]].max() - level_db[c - 3:c + 1].min() < s.noise_jump_db:
            continue  # the next strong attack, seen early by the long window: no rise of its own
        found = chord_pitches(spectrum, c, c + 1, s, max_notes=1)
        if not found:
            continue
        level = partials_db(spectrum, found[0], 1)
        before = midi[max(0, c - 4):c]
        before = before[np.isfinite(before)]
        old = int(np.round(np.median(before))) if len(before) else None
        if found[0] != old and level[c + 1:c + 4].mean() - level[c - 3:c].mean() >= s.weak_onset_rise_db:
            confirmed.append(c)
        elif found[0] != old and slow_weak_rise(spectrum, found[0], c, later, early, old, s):
            confirmed.append(c)
            struck.append(c)
        elif level_db is not None and found[0] == old:
            # (up to the next strong onset: not the next note's attack)
            until = min(c + attack, int(later[0]) if len(later) else n)
            if level_db[c:until].max() - level_db[c - 3:c + 1].min() >= s.repeat_rise_db:
                confirmed.append(c)
    return confirmed, struck


def slow_weak_rise(spectrum: tuple[np.ndarray, np.ndarray], pitch: int, c: int,
                   later: np.ndarray, early: int, old: int | None, s: HearingSettings) -> bool:
    """Whether the fundamental of a new ``pitch`` (the magnitude spectrogram ``(S, freqs_hz)`` of
    the 186 ms window) rose ``s.weak_onset_rise_db`` over the ``early`` frames after frame ``c``
    (up to ``early`` frames before the next strong onset, ``later[0]``; at least 4 frames), from
    a steady level: its mean over the 3 frames before lies less than ``s.weak_onset_steady_db``
    above its lowest over the ``early`` frames before. ``pitch`` must not be one of the last
    one's (``old``) partials 2-6, nor a partial 2-4 of a pitch whose fundamental rose as much
    (then it is that note's partial: a note whose 2nd partial rose most). Off where
    ``s.weak_onset_steady_db`` is 0."""
    if s.weak_onset_steady_db <= 0 or c < early:
        return False
    if old is not None and pitch - old in HARMONIC_SEMITONES:
        return False
    end = min(c + 1 + early, int(later[0]) - early if len(later) else spectrum[0].shape[1])
    if end - (c + 1) < 4:
        return False

    def rise(q: int) -> float:
        fundamental = partials_db(spectrum, q, 1)
        before = float(fundamental[c - 3:c].mean())
        if before - float(fundamental[c - early:c + 1].min()) >= s.weak_onset_steady_db:
            return -np.inf  # a swell already under way, not a rise from a steady level
        return float(fundamental[c + 1:end].max()) - before

    if rise(pitch) < s.weak_onset_rise_db:
        return False
    lowest = hz_to_midi(s.fmin_hz)
    return not any(rise(pitch - k) >= s.weak_onset_rise_db for k in (12, 19, 24) if pitch - k >= lowest)


def segment_notes(onsets: np.ndarray, midi: np.ndarray, level_db: np.ndarray, frame_s: float,
                  s: HearingSettings, spectrum: tuple[np.ndarray, np.ndarray] | None = None,
                  short: tuple[np.ndarray, np.ndarray] | None = None,
                  struck: frozenset[int] = frozenset(),
                  named: dict[int, int] | None = None) -> list[NoteEvent]:
    """Notes from onset frames, a per-frame fractional MIDI pitch (nan where unvoiced), a
    per-frame level in dBFS and the magnitude spectrogram ``(S, freqs_hz)`` with the same frames
    (used to place legato notes; without it they start where their pitch is first heard). A note
    at an onset frame in ``struck`` (its fundamental steady before it, :func:`slow_weak_rise`)
    begins there: it is not moved back along a swell (:func:`swell_start`). ``named`` maps
    onset frames to the MIDI pitch heard there (:func:`flux_onsets`): each begins a note of
    that pitch, as a legato note does (its pitch is known)."""
    n = len(midi)
    attack = max(1, int(round(s.attack_window_s / frame_s)))
    min_frames = max(2, int(round(s.min_note_s / frame_s)))
    attacks = [int(a) for a in onsets if a < n]
    attack_at_start = bool(attacks) and attacks[0] == 0
    if not attack_at_start:
        attacks = [0] + attacks  # a note may sound from the start (no attack heard)
    bounds: list[int] = []
    legato: dict[int, tuple[int, int]] = {}  # bound -> (pitch, frame where it was first heard)
    for start, stop in zip(attacks, attacks[1:] + [n]):
        bounds.append(start)
        peak_db = float(level_db[start:min(stop, start + attack)].max())
        settle = max(min_frames, int(round(s.settle_s / frame_s)))
        # (followed past the next onset: a pitch change just before a late-heard attack holds on)
        ahead = min(n, stop + settle)
        loud = np.where(level_db[start:ahead] > peak_db - s.legato_range_db, midi[start:ahead], np.nan)
        previous = 0
        for change in pitch_changes(loud, settle):
            if settle <= change <= stop - start - min_frames:
                # the new note began where its own partials were last legato_onset_db below, after the last note
                # (back across the frames just before in which no pitch was heard, too: a soft
                # note's pitch is heard only once it has grown out of the last one's release)
                gap = unheard_before(loud, change)
                lo = max(min_frames, previous + min_frames,
                         change - int(round(s.legato_backtrack_s / frame_s)) - gap)
                if lo > change:
                    previous = change
                    continue
                if spectrum is None:
                    previous = change
                    bounds.append(start + change)
                    legato[start + change] = (int(np.nanmedian(loud[change:change + settle]).round()),
                                              start + change)
                    continue
                new_pitch = float(np.nanmedian(loud[change:change + settle]))
                # (what was heard last, before the frames with no pitch)
                heard_before = loud[max(0, change - gap - settle):change - gap]
                # (not the new pitch's glide into place: pYIN hears its first frames between the two)
                heard_before = heard_before[np.isfinite(heard_before)
                                            & (np.round(heard_before) != np.round(new_pitch))]
                old_pitch = float(np.round(np.median(heard_before))) if len(heard_before) else np.nan
                level = legato_rise_level(spectrum, new_pitch, float(loud[change]), old_pitch,
                                          s)[start + lo - 1:start + change + 1]
                if level[-1] - level.min() < s.legato_rise_db:
                    continue  # a note still ringing heard again as a louder one fades: not new
                if s.legato_own_rise and legato_leak_of_old_note(
                        spectrum, float(loud[change]), old_pitch, start + change, settle, s):
                    continue  # the old note's skirt in the next semitone, not a note of its own
                previous = change  # (a change that was no note does not bound the next one's rise)
                own = own_partials_db(spectrum, float(np.round(loud[change])) if s.legato_own_begin
                                      else new_pitch, old_pitch)
                if own is None:  # every partial is one of the old note's: where its sound dips
                    begin = start + lo - 1 + int(np.argmin(level_db[start + lo - 1:start + change + 1]))
                else:  # where its own partials were last legato_onset_db below their level then
                    first = start + lo - 1
                    settled = float(own[start + change:start + change + settle].max())
                    if s.legato_own_begin and s.legato_after_old_peak:
                        first = after_old_notes_peak(spectrum, float(np.round(loud[change])),
                                                     old_pitch, own, settled, first,
                                                     start + change, s)
                    window = own[first:start + change + 1]
                    below = np.nonzero(window < settled - s.legato_onset_db)[0]
                    begin = first + (int(below[-1]) + 1 if len(below) else
                                     len(window) - 1 - int(np.argmin(window[::-1])))
                bounds.append(begin)
                legato[begin] = (semitone_that_rose(spectrum, new_pitch, begin, start + change, s),
                                 start + change)
    for frame, pitch in (named or {}).items():
        bounds.append(frame)
        legato[frame] = (pitch, frame)
    kept: list[int] = []
    for b in sorted(set(bounds)):
        if kept and b - kept[-1] < min_frames:
            continue  # two onsets closer than the shortest note are one
        if kept and b - kept[-1] < attack and b < n and level_db[b] >= level_db[kept[-1]:b].max():
            # the sound is still rising: one attack, a slow one with two flux peaks (it starts
            # at the first), or a noise before a strike (the level hardly rose after the first)
            if (kept[-1] == 0 and not attack_at_start
                    or jump(level_db, kept[-1], n) < s.noise_jump_db) and kept[-1] not in legato:
                kept[-1] = b
            continue
        kept.append(b)
    bounds = [b for b in kept if b < n] + [n]
    loudest_db = float(level_db.max())
    noise_floor = noise_floor_db(level_db, frame_s)
    notes: list[NoteEvent] = []
    knock_like: dict[float, tuple[float, float]] = {}  # onset s -> knock_features of its note
    chords = 0
    calibration = OWN_VELOCITY_127_DBFS if s.own_loudness and spectrum is not None else VELOCITY_127_DBFS
    for start, stop in zip(bounds[:-1], bounds[1:]):
        if start in legato:  # a pitch change without an attack: its pitch is known
            pitch, heard = legato[start]
            peak_db = float(level_db[heard:min(stop, heard + attack)].max(initial=-120.0))
            if peak_db < loudest_db - s.floor_db:
                continue
            loud_db = peak_db if spectrum is None or not s.own_loudness else \
                note_loudness_db(spectrum, pitch, start, min(stop, heard + attack))
            notes.append(NoteEvent(onset_s=start * frame_s, pitch=pitch,
                                   velocity=velocity_from_db(loud_db, calibration),
                                   duration_s=(stop - start) * frame_s, loudness_db=loud_db))
            continue
        peak_db = float(level_db[start:min(stop, start + attack)].max())
        if peak_db < loudest_db - s.floor_db:
            continue
        if start == 0 and float(level_db[:stop].max()) < noise_floor + s.noise_floor_margin_db \
                and peak_db < loudest_db - s.noise_below_loudest_db:
            continue  # the recording's noise floor from its first sample, never risen out of
        top = start + int(np.argmax(level_db[start:min(stop, start + attack)]))
        quiet = np.nonzero(level_db[top:stop] < peak_db - s.silence_db)[0]
        end = top + int(quiet[0]) if len(quiet) else stop
        pitches = midi[top:end]  # from the attack's peak: the rise before it is noisy
        pitches = pitches[np.isfinite(pitches)]
        unvoiced = len(pitches) < 2
        under_ringing = False  # pYIN's pitch is under a stronger fundamental of a note ringing on
        if unvoiced:
            # pYIN heard no pitch (a short note under one still ringing): if the sound lasts as
            # long as a settled pitch, the spectrum that rose at the attack names it
            pitch = unvoiced_pitch(spectrum, start, top, end, frame_s, s) \
                if spectrum is not None and start > 0 else None
            if pitch is None:
                continue
        else:
            pitch = int(np.round(np.median(pitches)))
            if spectrum is not None and start > 0:
                pitch = newest_pitch(spectrum, pitches, start, top, s)
            if spectrum is not None:
                heard_pitch = pitch
                pitch = pitch_with_its_fundamental(spectrum, pitch, start, top, s)
                under_ringing = pitch == heard_pitch and start > 0 and \
                    pitch_with_its_fundamental(spectrum, pitch, 0, top, s) != pitch
                pitch = dyad_note_heard_as_subharmonic(spectrum, pitch, start, top, s)
                if s.salience_octaves:
                    pitch = relative_with_most_salience(spectrum, pitch, start, top, s)
                under_ringing = under_ringing and pitch == heard_pitch
        rise_db = peak_db - float(level_db[max(0, start - 2):start + 1].min())
        masked = False  # a soft note under a louder one still ringing (no level rise of its own)
        restruck = False  # a ringing string stopped and plucked again more softly
        chord = chord_pitches(spectrum, start, top, s) if spectrum is not None else []
        if (not unvoiced and notes and rise_db < s.rejoin_rise_db
                and (pitch - notes[-1].pitch in HARMONIC_SEMITONES
                     and int(np.round(np.median(pitches))) == notes[-1].pitch
                     or pitch == notes[-1].pitch - 12 and bool(chord)
                     and not own_partials_rose(spectrum, pitch, start, top, s))
                and all(q - notes[-1].pitch in HARMONIC_SEMITONES | {0} for q in chord)
                and notes[-1].onset_s + notes[-1].duration_s >= start * frame_s - frame_s):
            # the last note's own partial swelling (pYIN still hears that note), or pYIN hearing
            # its lower octave where only that note's partials rose: it goes on
            last = notes.pop()
            notes.append(NoteEvent(last.onset_s, last.pitch, last.velocity,
                                   end * frame_s - last.onset_s, None, last.loudness_db))
            continue
        if spectrum is not None:
            # a chord, whose notes pYIN did not hear (it hears their common subharmonic):
            # keep its top voice
            if len(chord) > 1 and not {pitch - 12, pitch, pitch + 12} & set(chord):
                common = common_fundamental(spectrum, chord, start, top, s) \
                    if s.chord_common_fundamental else None
                if common is not None:  # one note's partials, its fundamental masked
                    pitch = common
                else:
                    pitch = max(chord)
                    chords += 1
            # a soft note under a louder one still ringing: pYIN hears the mixture, the
            # spectrum that rose at the onset hears the new note
            elif start > 0 and rise_db < s.masked_rise_db:
                masked = True
                # (an octave of pYIN's pitch only when a louder note still ringing there, not
                # pYIN's octave error, is what held a stronger fundamental at the attack)
                octaves = {pitch} if under_ringing else {pitch - 12, pitch, pitch + 12}
                if chord and chord[0] not in octaves and \
                        not pyin_pitch_rose_instead(spectrum, pitch, chord[0], start, top, s):
                    pitch = chord[0]
                if rise_of(spectrum, pitch, start, top) < s.new_partial_db:
                    # unless a bowed or blown note swells there (no attack peak of its own)
                    slow = slow_attack_pitch(spectrum, midi, start, end, frame_s, s)
                    if slow is None or (notes and notes[-1].pitch == slow):
                        # (or a ringing string at that pitch was stopped and plucked again)
                        restruck = bool(notes) and notes[-1].pitch == pitch and s.stopped_repluck \
                            and stopped_and_plucked_again(level_db, start,
                                                          int(round(notes[-1].onset_s / frame_s)), attack, s)
                        if not restruck and s.string_repluck_dip_db > 0 and short is not None:
                            restruck = replucked_under_others(short, pitch, start, attack, notes, s)
                        if not restruck:
                            ran_on(notes, pitch, start, end, frame_s)
                            continue  # no level rise and no new partial: a flux peak in noise
                    else:
                        pitch = slow
        features = knock_features(spectrum, pitch, start, top, frame_s, s) if spectrum is not None \
            else (np.nan, np.nan, np.nan)
        # the one tone that rose, where the spectrum names another pitch than the one heard (a
        # pure knock is heard an octave under, its tone in the heard pitch's harmonic band)
        tone: tuple[float, ...] = (np.nan, np.nan)
        if s.knock_tone and len(chord) == 1 and chord[0] != pitch:
            tone = knock_features(spectrum, chord[0], start, top, frame_s, s)
            above_db = float(partials_db(spectrum, chord[0], 1)[top:top + 3].mean()
                             - partials_db(spectrum, pitch, 1)[top:top + 3].mean())
            tone = tone[:2] if tone[2] >= s.new_partial_db and above_db >= s.knock_tone_db \
                else (np.nan, np.nan)
        if start > 0 and features[2] < s.stale_rise_db and features[1] < s.knock_harmonic_db \
                and not restruck:
            ran_on(notes, pitch, start, end, frame_s)
            continue  # nothing new at this pitch: a knock heard through a note still ringing
        if unvoiced and not features[1] >= s.knock_harmonic_db:
            continue  # a pitchless sound named from the spectrum is a note only with harmonics
        if (notes and notes[-1].pitch == pitch and rise_db < s.rejoin_rise_db
                and notes[-1].onset_s + notes[-1].duration_s >= start * frame_s - frame_s
                and not restruck
                and not struck_again(level_db, spectrum, pitch, start, rise_db,
                                     int(round(notes[-1].onset_s / frame_s)), attack, s)):
            last = notes.pop()
            notes.append(NoteEvent(last.onset_s, pitch, last.velocity,
                                   end * frame_s - last.onset_s, None, last.loudness_db))
            continue
        own_db = note_loudness_db(spectrum, pitch, start, min(stop, start + attack)) \
            if spectrum is not None and (s.own_loudness or masked) else peak_db
        if masked and peak_db - own_db > s.faint_masked_db:
            ran_on(notes, pitch, start, end, frame_s)
            continue  # nothing of its own at that pitch: the louder note's leak, not a note
        loud_db = own_db if s.own_loudness else peak_db
        begin = start
        if short is not None and start > 0 and start not in struck:
            earliest = int(np.ceil(notes[-1].onset_s / frame_s)) + min_frames if notes else 1
            begin = swell_start(short, pitch, notes[-1].pitch if notes else np.nan, start, top,
                                earliest, frame_s, s)
            if notes and notes[-1].pitch == pitch:  # a note repeated: where the level rose
                begin = rise_start(level_db, start, max(earliest, start - int(round(s.swell_s / frame_s))),
                                   loudest_db - s.floor_db)
        notes.append(NoteEvent(onset_s=begin * frame_s, pitch=pitch,
                               velocity=velocity_from_db(loud_db, calibration),
                               duration_s=(end - begin) * frame_s, loudness_db=loud_db))
        if spectrum is not None:
            knock_like[notes[-1].onset_s] = features[:2] + tone
    if chords:
        log.warning("heard %d chord(s); each was reduced to its top voice", chords)
    return without_knocks(notes, knock_like, s)


def ran_on(notes: list[NoteEvent], pitch: int, start: int, end: int, frame_s: float) -> None:
    """Let the last of ``notes`` sound on to frame ``end`` when the onset at frame ``start`` was
    found to be no note of its own and the last note, at the same ``pitch``, lasted up to it (it
    ended there only because that onset bounded it): a steady tone with a flux peak in its first
    frames, or a knock through a ringing note, does not cut the note short. ``frame_s``: seconds
    per frame."""
    if not notes or notes[-1].pitch != pitch:
        return
    last = notes[-1]
    if last.onset_s + last.duration_s < start * frame_s - 0.5 * frame_s:
        return  # it had gone quiet before that onset
    notes[-1] = NoteEvent(last.onset_s, last.pitch, last.velocity,
                          max(last.duration_s, end * frame_s - last.onset_s), last.intensity,
                          last.loudness_db)


def noise_floor_db(level_db: np.ndarray, frame_s: float, window_s: float = 0.25) -> float:
    """The recording's noise floor, in dBFS: the lowest median level over any ``window_s`` of it
    (``level_db``: one level per frame, ``frame_s`` apart). A render's silence gives -120 dB; a
    microphone's take, its hiss and hum."""
    width = max(1, int(round(window_s / frame_s)))
    if len(level_db) <= width:
        return float(np.median(level_db))
    from numpy.lib.stride_tricks import sliding_window_view

    return float(np.median(sliding_window_view(level_db, width), axis=1).min())


def note_loudness_db(spectrum: tuple[np.ndarray, np.ndarray], pitch: int, start: int, stop: int,
                     n_partials: int = 8) -> float:
    """A note's own loudness, in dB re full scale (the RMS of a sinusoid of the same power): the
    largest power of its partials 1 to ``n_partials`` from onset frame ``start`` to ``stop``, less
    what they held just before the onset (a note still ringing at its pitch or partials does not
    make the new one louder; at most 13 dB is taken off). Other notes still ringing at other
    pitches do not count at all, unlike the whole mixture's level."""
    S = spectrum[0]
    power = partials_power(spectrum, pitch, n_partials)
    peak = float(power[start:max(stop, start + 1)].max())
    before = float(power[max(0, start - 3):start].mean()) if start > 0 else 0.0
    added = max(peak - before, 0.05 * peak, 1e-12)
    # a sinusoid of amplitude A peaks at A * n_fft / 4 in a Hann-windowed STFT; its RMS is A / sqrt 2
    n_fft = 2 * (S.shape[0] - 1)
    return float(10.0 * np.log10(added) - 20.0 * np.log10(n_fft / 4.0) - 10.0 * np.log10(2.0))


def unvoiced_pitch(spectrum: tuple[np.ndarray, np.ndarray], start: int, top: int, end: int,
                   frame_s: float, s: HearingSettings) -> int | None:
    """The pitch of a sound from onset frame ``start`` (attack peak ``top``) to ``end`` in which
    pYIN heard none: the strongest by harmonic salience of the spectrum that rose at the attack
    (or its lower octave, if that one's fundamental rose about as much, ``s.rise_margin_db``:
    salience may name a note's 2nd harmonic), if its fundamental rose ``s.weak_onset_rise_db``;
    None if not, or if the sound is shorter than ``s.settle_s`` (a transient, not a note)."""
    if end - start < max(2, int(round(s.settle_s / frame_s))):
        return None
    found = chord_pitches(spectrum, start, top, s, max_notes=1)
    if not found:
        return None
    low, high = (rise_of(spectrum, q, start, top) for q in (found[0] - 12, found[0]))
    if low >= s.weak_onset_rise_db and low >= high - s.rise_margin_db:
        return found[0] - 12
    return found[0] if high >= s.weak_onset_rise_db else None


def swell_start(short: tuple[np.ndarray, np.ndarray], pitch: int, previous: float, start: int,
                top: int, earliest: int, frame_s: float, s: HearingSettings) -> int:
    """Where a note heard at onset frame ``start`` (attack peak ``top``) began, from a short-window
    spectrogram ``short`` (46 ms: a long window smears any onset): the frame after its own
    partials (not shared with the ``previous`` pitch) were last ``s.legato_onset_db`` below
    their level at its peak (within 0.1 s of ``top``), if that is not after ``start`` and at most
    ``s.swell_s`` (a blown or bowed note swells under the last one's release before its level
    peaks), or where that swell began (``s.swell_step_db``, ``s.swell_min_s``); never before
    frame ``earliest``. Pitches whose partials the short window cannot
    resolve keep ``start``."""
    own = own_partials_db(short, pitch, previous)
    first = max(1, earliest, start - int(round(s.swell_s / frame_s)))
    if own is None or own[top] <= -100.0 or first >= start:
        return start
    peak = int(top + np.argmax(own[top:top + max(1, int(round(0.1 / frame_s)))]))
    below = np.nonzero(own[first:peak + 1] < own[peak] - s.legato_onset_db)[0]
    if len(below) and first + int(below[-1]) + 1 <= start:
        begin = first + int(below[-1]) + 1
        rose = begin
        while rose - 1 >= first and own[rose - 1] < own[rose] - s.swell_step_db:
            rose -= 1  # back along the swell, while it still rose this steeply
        return rose if (begin - rose) * frame_s >= s.swell_min_s else begin
    return start


def pyin_pitch_rose_instead(spectrum: tuple[np.ndarray, np.ndarray], heard: int, rose: int,
                            start: int, top: int, s: HearingSettings) -> bool:
    """Whether a masked note is pYIN's pitch ``heard``, not ``rose``, the pitch whose harmonics
    rose most at onset frame ``start`` (peak ``top``): ``rose``'s fundamental did not rise
    ``s.new_partial_db``, ``heard``'s rose more, ``heard`` is none of ``rose``'s partials 2-6,
    and is no leak of it (within ``s.legato_range_db`` of its level). An onset heard late, when
    the new note had begun rising, looks like this."""
    if heard - rose in HARMONIC_SEMITONES:
        return False
    rise_heard, rise_rose = (rise_of(spectrum, q, start, top) for q in (heard, rose))
    if rise_rose >= min(s.new_partial_db, rise_heard):
        return False
    return float(partials_db(spectrum, heard, 1)[top]) > \
        float(partials_db(spectrum, rose, 1)[top]) - s.legato_range_db


def pitch_with_its_fundamental(spectrum: tuple[np.ndarray, np.ndarray], pitch: int, start: int,
                               top: int, s: HearingSettings) -> int:
    """MIDI ``pitch``, or the note whose fundamental the spectrum holds at the attack peak (frame
    ``top``) instead: the octave above if the heard fundamental is ``s.missing_fundamental_db``
    below the octave's (pYIN's period doubling on a high note: a C7 heard as C6 with nothing at
    C6), else a semitone neighbour whose fundamental is ``s.neighbour_fundamental_db`` above the
    heard one's (pYIN pulled between two semitones by a bar's inharmonic partials). The octave
    only if its fundamental rose ``s.new_partial_db`` from before onset frame ``start``, or the
    heard one did not (nothing new there: a note struck again while ringing, heard doubled): a
    louder note ringing on is no evidence against a soft new one whose own fundamental rose at
    ``pitch``, and the masked note rescue refuses octaves. (A neighbour needs no rise: that rescue undoes a rename to a
    ringing neighbour, and a note struck again while ringing may not rise, its phase cancelling.)"""
    here = float(partials_db(spectrum, pitch, 1)[top])
    if float(partials_db(spectrum, pitch + 12, 1)[top]) - here >= s.missing_fundamental_db \
            and (start == 0 or rise_of(spectrum, pitch + 12, start, top) >= s.new_partial_db
                 or rise_of(spectrum, pitch, start, top) < s.new_partial_db):
        return pitch + 12
    for neighbour in (pitch - 1, pitch + 1):
        if float(partials_db(spectrum, neighbour, 1)[top]) - here >= s.neighbour_fundamental_db:
            return neighbour
    return pitch


def own_partials_rose(spectrum: tuple[np.ndarray, np.ndarray], pitch: int, start: int, top: int,
                      s: HearingSettings) -> bool:
    """Whether any odd partial (1, 3, 5) of MIDI ``pitch`` rose ``s.new_partial_db`` from before
    onset frame ``start`` to the attack peak ``top``: those are none of its upper octave's
    harmonics, so a note an octave under one still ringing shows there and a swelling partial of
    the ringing note does not."""
    return any(rise_of(spectrum, pitch + 12.0 * np.log2(k), start, top) >= s.new_partial_db
               for k in (1, 3, 5))


def dyad_note_heard_as_subharmonic(spectrum: tuple[np.ndarray, np.ndarray], pitch: int,
                                   start: int, top: int, s: HearingSettings) -> int:
    """MIDI ``pitch``, or, if the spectrum at the attack peak (frame ``top``) holds nothing at its
    partials 1-3 (all ``s.subharmonic_db`` below the strongest of its partials 4-8), the one of
    partials 2-8 that rose most since onset frame ``start`` (the lowest within
    ``s.rise_margin_db`` of the most, and at least ``s.weak_onset_rise_db``): a new note over a
    string still ringing a third or fourth away, which pYIN hears as their common subharmonic
    (F#4 over D4 heard as D2)."""
    low = max(float(partials_db(spectrum, pitch + 12.0 * np.log2(k), 1)[top]) for k in (1, 2, 3))
    high = {k: float(partials_db(spectrum, pitch + 12.0 * np.log2(k), 1)[top]) for k in range(4, 9)}
    if max(high.values()) - low < s.subharmonic_db:
        return pitch
    rises = {k: rise_of(spectrum, pitch + 12.0 * np.log2(k), start, top) for k in range(2, 9)}
    most = max(rises.values())
    if not np.isfinite(most) or most < s.weak_onset_rise_db:
        return pitch  # nothing new there: another note's partial still ringing
    # the lowest that rose about as much (the new note's fundamental, not its own partials)
    rose = min(k for k, rise in rises.items() if rise >= most - s.rise_margin_db)
    return int(round(pitch + 12.0 * np.log2(rose)))


def rose_at_attack(spectrum: tuple[np.ndarray, np.ndarray], start: int, top: int) -> np.ndarray:
    """The magnitude (one value per bin of ``spectrum``) that rose from the 3 frames before onset
    frame ``start`` (nothing before the file's first frame) to the 3 from the attack peak
    ``top``; 0 where it fell."""
    S, freqs = spectrum
    before = S[:, max(0, start - 3):start].mean(axis=1) if start > 0 else np.zeros(len(freqs))
    return np.maximum(S[:, top:top + 3].mean(axis=1) - before, 0.0)


def relative_with_most_salience(spectrum: tuple[np.ndarray, np.ndarray], pitch: int, start: int,
                                top: int, s: HearingSettings) -> int:
    """MIDI ``pitch``, or the pitch of most harmonic salience (subharmonic summation, partials
    1-8 weighted 0.84 ** (k - 1), Klapuri 2006's and Hermes 1988's form) in the magnitude that rose
    from the 3 frames before onset frame ``start`` to the 3 from the attack peak ``top``, over
    every MIDI pitch from ``s.fmin_hz`` to ``s.fmax_hz``, if that pitch lies one of
    :data:`RELATIVE_SEMITONES` above ``pitch`` (pYIN heard its subharmonic); otherwise
    ``pitch`` (a most salient pitch unrelated to it is left to the masked-note and chord rules).
    Partials above the spectrum's top bin are not counted."""
    freqs = spectrum[1]
    rose = rose_at_attack(spectrum, start, top)
    low, high = int(np.ceil(hz_to_midi(s.fmin_hz))), int(np.floor(hz_to_midi(s.fmax_hz)))
    pitches, bounds, weights = salience_bins(freqs, low, high)
    # the largest bin of each band: maximum.reduceat over [lo, hi) pairs (hi may be the end)
    peaks = np.maximum.reduceat(np.append(rose, 0.0), bounds.ravel())[::2].reshape(weights.shape)
    best = int(pitches[int(np.argmax((weights * peaks).sum(axis=1)))])
    if best - pitch not in RELATIVE_SEMITONES:
        return pitch
    if s.salience_own_partials_db > 0 and best - pitch == 12 and low <= pitch <= high and \
            own_partials_heard_db(peaks[pitch - low], weights[pitch - low] > 0, 2) \
            >= -s.salience_own_partials_db:
        return pitch  # pYIN's pitch has odd partials: its own note, its 2nd partial the strongest
    return best


def own_partials_heard_db(peaks: np.ndarray, valid: np.ndarray, ratio: int) -> float:
    """How loud (dB) the strongest of a pitch's partials that are *not* partials of its
    relative ``ratio`` times higher is, against the strongest that are (partials 1 to
    ``len(peaks)``: ``peaks`` their magnitudes, ``valid`` those counted); -inf where the relative's
    partials hold everything, +inf where nothing was heard at them. A sound ``ratio`` times higher
    has nothing at the others: pYIN heard its subharmonic."""
    partial = np.arange(1, len(peaks) + 1)
    shared = valid & (partial % ratio == 0)
    own = valid & (partial % ratio != 0)
    top_shared = float(peaks[shared].max(initial=0.0))
    top_own = float(peaks[own].max(initial=0.0))
    if top_shared <= 0:
        return float("inf")
    if top_own <= 0:
        return float("-inf")
    return 20.0 * float(np.log10(top_own / top_shared))


def salience_bins(freqs: np.ndarray, low: int, high: int, n_partials: int = 8,
                  decay: float = 0.84) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For MIDI pitches ``low`` to ``high``: the pitches, the ``[lo, hi)`` bin bounds of their
    partials 1 to ``n_partials`` in ``freqs`` (Hz, sorted: :func:`quarter_tone_band`'s bins),
    shape ``(pitches, partials, 2)``, and each partial's weight ``decay ** (k - 1)``, 0 from the
    first partial on that is at or above the top bin or has no bin (as if the sum stopped there)."""
    pitches = np.arange(low, high + 1)
    hz = midi_to_hz(pitches.astype(float))[:, None] * np.arange(1, n_partials + 1)[None, :]
    lo = np.searchsorted(freqs, hz * 2 ** (-1 / 24), "left")
    hi = np.searchsorted(freqs, hz * 2 ** (1 / 24), "right")
    valid = np.cumprod((hz < freqs[-1]) & (hi > lo), axis=1).astype(bool)
    weights = np.where(valid, decay ** np.arange(n_partials)[None, :], 0.0)
    lo, hi = np.where(valid, lo, 0), np.where(valid, hi, 1)
    return pitches, np.stack([lo, hi], axis=-1), weights


def rise_start(level_db: np.ndarray, start: int, earliest: int, floor_db: float) -> int:
    """The frame, at most back to ``earliest``, from which ``level_db`` (one level per frame, dBFS)
    rose without pause to onset frame ``start``, from above ``floor_db`` (dBFS, absolute: not from
    silence): a slow attack's beginning, which the onset detector's backtracking
    (``backtrack_s``) stops short of."""
    begin = start
    while begin - 1 >= earliest and floor_db < level_db[begin - 1] < level_db[begin]:
        begin -= 1
    return begin


def rise_of(spectrum: tuple[np.ndarray, np.ndarray], pitch: float, start: int, top: int) -> float:
    """How much (dB) the fundamental of MIDI ``pitch`` rose from the 3 frames before onset frame
    ``start`` to the 3 from the attack peak ``top``; NaN where there is no frame before ``start``
    (a note at the recording's first frame: nothing to rise from)."""
    if start <= 0:
        return float("nan")
    level = partials_db(spectrum, pitch, 1)
    return float(level[top:top + 3].mean() - level[max(0, start - 3):start].mean())


def slow_attack_pitch(spectrum: tuple[np.ndarray, np.ndarray], midi: np.ndarray, start: int,
                      end: int, frame_s: float, s: HearingSettings) -> int | None:
    """The pitch of a note that swells (a bowed or blown note: no attack peak), from onset frame
    ``start`` to ``end``: the pitch pYIN hears once it has settled (``s.settle_s`` after the onset),
    if that pitch's fundamental rises ``s.new_partial_db`` within ``s.slow_attack_s`` of the onset;
    else None."""
    settle = max(2, int(round(s.settle_s / frame_s)))
    late = midi[start + settle:end]
    late = late[np.isfinite(late)]
    needed = s.new_partial_db
    if len(late) >= settle:
        pitch = int(np.round(np.median(late)))
    elif end - start >= 2 * settle:  # pYIN hears no settled pitch: the spectrum that swelled names it
        found = chord_pitches(spectrum, start, start + settle, s, max_notes=1)
        if not found:
            return None
        pitch, needed = found[0], s.weak_onset_rise_db
    else:
        return None
    own = partials_db(spectrum, pitch, 1)
    window = own[start:min(len(own), start + max(3, int(round(s.slow_attack_s / frame_s))))]
    if window.max() - own[max(0, start - 3):start].mean() < needed:
        return None
    return pitch


def without_knocks(notes: list[NoteEvent], features: dict[float, tuple[float, ...]],
                   s: HearingSettings) -> list[NoteEvent]:
    """``notes`` less the room's knocks: sounds whose fundamental died ``s.knock_decay_db``
    faster than the recording's median heard sound and that had no harmonics
    (``features``: by onset time, :func:`knock_features`' decay and harmonic rise at the heard
    pitch, optionally followed by the same two at the tone that rose, ``s.knock_tone``; notes
    without are kept)."""
    decays = np.array([f[0] for f in features.values()], float)
    decays = decays[np.isfinite(decays)]
    if len(decays) < 3:
        return notes
    median = float(np.median(decays))
    kept = []
    for note in notes:
        decay, harmonic, *tone = features.get(note.onset_s, (np.nan, np.nan))
        if np.isfinite(decay) and decay >= median + s.knock_decay_db and harmonic < s.knock_harmonic_db:
            continue
        if tone and np.isfinite(decay) and np.isfinite(tone[0]) \
                and decay >= median + s.knock_decay_db and tone[0] >= median + s.knock_decay_db \
                and tone[1] < s.knock_harmonic_db:
            continue  # a knock whose "harmonics" were its own pure tone
        if np.isfinite(decay) and decay >= median + s.fast_knock_decay_db \
                and harmonic < s.fast_knock_harmonic_db:
            continue  # a knock dying far faster still, its harmonic bands lifted by its noise
        kept.append(note)
    return kept


def chord_pitches(spectrum: tuple[np.ndarray, np.ndarray], start: int, top: int,
                  s: HearingSettings, max_notes: int = 5) -> list[int]:
    """MIDI pitches sounding together from onset frame ``start``, strongest first, by iterative
    harmonic salience and cancellation (Klapuri 2006) on the magnitude that *rose* at the onset
    (so notes still ringing from before are not counted). A pitch is kept while its salience is
    at least ``s.chord_salience`` times the first one's; pitches at a harmonic (2 to 6) of another
    found pitch are its partials, not notes."""
    freqs = spectrum[1]
    rose = rose_at_attack(spectrum, start, top)
    low = int(np.ceil(hz_to_midi(s.fmin_hz)))
    high = int(np.floor(hz_to_midi(min(s.fmax_hz, freqs[-1] / 2))))
    bins = partial_bins(freqs, low, high)
    layout = _salience_layout(np.asarray(freqs, np.float64).tobytes(), low, high)
    pitches, flat, starts, rows, harmonics = layout
    residual, found, first = rose.copy(), [], None
    for _ in range(max_notes):
        salience = harmonic_salience(residual, flat, starts, rows, harmonics, len(pitches))
        best = int(np.argmax(salience))  # (the lowest pitch of the most salience)
        q = int(pitches[best])
        if first is None:
            first = salience[best]
        if first <= 0 or salience[best] < s.chord_salience * first:
            break
        found.append(q)
        for b in bins[q]:
            residual[b] = 0.0
    return [q for q in found if not any(q - f in HARMONIC_SEMITONES for f in found)]


def harmonic_salience(residual: np.ndarray, flat: np.ndarray, starts: np.ndarray,
                      rows: np.ndarray, harmonics: np.ndarray, n_pitches: int) -> np.ndarray:
    """Per pitch of :func:`_salience_layout`, the sum over its partials k = 1, 2, ... of the
    largest magnitude of ``residual`` (one per bin) in partial k's band, divided by k; summed
    in the order of k and in ``residual``'s precision, as :func:`chord_pitches` has always
    summed them (a partial with no bin adds nothing)."""
    if not len(starts):
        return np.zeros(n_pitches, dtype=residual.dtype)
    largest = np.maximum.reduceat(residual[flat], starts)
    table = np.zeros((int(harmonics.max(initial=0)), n_pitches), dtype=residual.dtype)
    table[harmonics - 1, rows] = largest
    total = np.zeros(n_pitches, dtype=residual.dtype)
    for k, row in enumerate(table, 1):
        total = total + row / k
    return total


@lru_cache(maxsize=8)
def _salience_layout(freqs_bytes: bytes, low: int, high: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(pitches, flat, starts, rows, harmonics)`` of :func:`partial_bins` laid out for
    :func:`harmonic_salience`: the bins of every nonempty partial band one after the other
    (``flat``), where each band starts in it, and each band's pitch (row) and harmonic number."""
    bins = _partial_bins(freqs_bytes, low, high)
    pitches = np.array(sorted(bins))
    flat, starts, rows, harmonics = [], [], [], []
    for row, q in enumerate(pitches):
        for k, b in enumerate(bins[int(q)], 1):
            if len(b):
                starts.append(sum(len(f) for f in flat))
                flat.append(b)
                rows.append(row)
                harmonics.append(k)
    layout = (pitches, np.concatenate(flat) if flat else np.zeros(0, np.intp),
              np.array(starts, np.intp), np.array(rows, np.intp), np.array(harmonics, np.intp))
    for a in layout:
        a.setflags(write=False)
    return layout


def common_fundamental(spectrum: tuple[np.ndarray, np.ndarray], chord: list[int], start: int,
                       top: int, s: HearingSettings) -> int | None:
    """The one MIDI pitch of which every pitch of ``chord`` (:func:`chord_pitches` at onset frame
    ``start``, attack peak ``top``) is a partial 2-6 (:data:`HARMONIC_SEMITONES`), if its own
    low partials rose: one of the chord's pitches is its 2nd or 3rd partial, or its fundamental
    rose ``s.new_partial_db``. None if there is no such pitch (the highest, if several) within
    ``s.fmin_hz`` to ``s.fmax_hz``. A note whose fundamental a semitone neighbour still ringing
    masks shows, in the spectrum that rose, only its upper partials, which salience names as
    two pitches (a koto F4 under a ringing E4 heard as [C6, A6], its 3rd and 5th partials);
    a triad's notes, partials 4-6 of a pitch two octaves under its root, with nothing at that
    pitch's partials 1-3, stay a chord."""
    low, high = hz_to_midi(s.fmin_hz), hz_to_midi(s.fmax_hz)
    candidates = {c - h for c in chord for h in HARMONIC_SEMITONES}
    for q in sorted(candidates, reverse=True):
        if not low <= q <= high or not all(c - q in HARMONIC_SEMITONES for c in chord):
            continue
        if any(c - q in (12, 19) for c in chord) or \
                rise_of(spectrum, q, start, top) >= s.new_partial_db:
            return int(q)
    return None


def partial_bins(freqs: np.ndarray, low: int, high: int) -> dict[int, tuple[np.ndarray, ...]]:
    """For MIDI pitches ``low`` to ``high``: the indices of the bins of ``freqs`` (Hz) within a
    quarter tone of each of its first six partials below the top bin (:func:`quarter_tone_band`).
    Cached by the frequencies' values: :func:`chord_pitches` asks for the same ones at every
    attack. The arrays are shared between calls and read-only; the mapping is a fresh copy."""
    return dict(_partial_bins(np.asarray(freqs, np.float64).tobytes(), low, high))


@lru_cache(maxsize=8)
def _partial_bins(freqs_bytes: bytes, low: int, high: int) -> dict[int, tuple[np.ndarray, ...]]:
    freqs = np.frombuffer(freqs_bytes, np.float64)
    bins = {}
    for q in range(low, high + 1):
        f0 = midi_to_hz(q)
        bins[q] = tuple(np.nonzero(quarter_tone_band(freqs, k * f0))[0]
                        for k in range(1, 7) if k * f0 < freqs[-1])
        for b in bins[q]:
            b.setflags(write=False)
    return bins


def newest_pitch(spectrum: tuple[np.ndarray, np.ndarray], pitches: np.ndarray, start: int,
                 top: int, s: HearingSettings) -> int:
    """The note a segment's attack added: of the pitches pYIN heard in it (and the octaves and
    neighbours of their median), the one whose fundamental rose most across the onset frame
    ``start`` (to the attack peak ``top``). The median pYIN pitch is kept unless another rose ``s.rise_margin_db`` more;
    this catches a soft note heard through a louder one still ringing, where pYIN often hears the
    old note or a common subharmonic."""
    median = semitone_that_rose(spectrum, float(np.median(pitches)), start, top, s)
    values, counts = np.unique(np.round(pitches).astype(int), return_counts=True)
    candidates = {median - 12, median, median + 12, median + 19, median + 24} | \
        set(values[counts >= 2].tolist())
    before = slice(max(0, start - 3), start)
    after = slice(top, top + 3)

    def rise(pitch: int) -> float:  # the fundamental only: bars and bells are not harmonic
        level = partials_db(spectrum, pitch, 1)
        return float(level[after].mean() - level[before].mean())

    if rise(median) > s.new_partial_db:  # pYIN's pitch is a new sound: keep it
        return median
    if s.newest_swell_db > 0:  # a slow attack begun before the flux peak: pYIN's pitch is new
        level = partials_db(spectrum, median, 1)
        back = max(0, start - int(round(s.swell_s / (s.hop_s or 1.0))))
        if back >= 3 and level[after].mean() - level[back - 3:back].mean() >= s.newest_swell_db:
            return median
    rises = {p: rise(p) for p in candidates if s.fmin_hz <= midi_to_hz(p) <= s.fmax_hz}
    if not rises:
        return median
    best = max(rises, key=lambda p: (rises[p], -p))
    return best if rises[best] > rises.get(median, -np.inf) + s.rise_margin_db else median


def semitone_that_rose(spectrum: tuple[np.ndarray, np.ndarray], pitch: float, start: int,
                       top: int, s: HearingSettings) -> int:
    """The MIDI number of a fractional pYIN pitch: the nearest one, unless the pitch lies more
    than ``s.between_semitones`` from it (pYIN hears the mixture of a new note and one still
    ringing between the two): then of the two neighbours the one whose fundamental rose more
    from frame ``start`` to ``top`` (the other only catches the window's leak)."""
    nearest = int(np.round(pitch))
    if abs(pitch - nearest) <= s.between_semitones:
        return nearest
    other = nearest + (1 if pitch > nearest else -1)
    before, after = slice(max(0, start - 3), start), slice(top, top + 3)

    def rise(p: int) -> float:
        level = partials_db(spectrum, p, 1)
        return float(level[after].mean() - level[before].mean())

    return other if rise(other) > rise(nearest) else nearest


def knock_features(spectrum: tuple[np.ndarray, np.ndarray], pitch: float, start: int, top: int,
                   frame_s: float, s: HearingSettings) -> tuple[float, float, float]:
    """``(decay_db, harmonic_rise_db, own_rise_db)`` of the sound whose attack is at frame
    ``start`` (peak at ``top``) and whose pitch is ``pitch``: how far its fundamental fell within
    ``s.knock_decay_s`` of the peak, how much more its harmonics 2-4 rose across the attack than
    the spectrum half-way between them did (the largest of the three), and how much its partials
    1-3 together rose (dB)."""
    S, _ = spectrum
    n = S.shape[1]
    later = min(n - 1, top + max(1, int(round(s.knock_decay_s / frame_s))))
    fundamental = partials_db(spectrum, pitch, 1)
    decay = float(fundamental[top] - fundamental[later])
    before, after = slice(max(0, start - 3), start), slice(top, min(n, top + 3))

    def rise(level: np.ndarray) -> float:
        return float(level[after].mean() - level[before].mean()) if start > 0 else float(level[after].mean())

    def band_db(semitones: float) -> np.ndarray:
        return partials_db(spectrum, pitch + semitones, 1)

    harmonic = [rise(band_db(12.0 * np.log2(k))) for k in (2, 3, 4)]
    between = [rise(band_db(12.0 * np.log2(k + 0.5))) for k in (1, 2, 3)]
    return decay, float(max(harmonic) - np.median(between)), rise(partials_db(spectrum, pitch, 3))


def struck_again(level_db: np.ndarray, spectrum: tuple[np.ndarray, np.ndarray] | None,
                 pitch: int, start: int, rise_db: float, last_onset: int, attack: int,
                 s: HearingSettings) -> bool:
    """Whether an attack at onset frame ``start`` (level rise ``rise_db``, dB) at the last note's
    ``pitch`` (its onset frame ``last_onset``) is a new note rather than that note going on:
    bowed or blown again (the level, dBFS per frame, dipped ``s.repeat_dip_db`` into the onset,
    then rose ``s.legato_rise_db``), or a string plucked again under louder ones (its own
    fundamental rose ``s.repluck_rise_db`` from its dip, looked back only past the last note's
    own ``attack`` frames: not that attack's rise)."""
    if rise_db >= s.legato_rise_db and start > 0 and \
            float(level_db[max(0, start - attack):start].max()
                  - level_db[max(0, start - 2):start + 1].min()) >= s.repeat_dip_db:
        return True
    return spectrum is not None and \
        fundamental_rise_db(spectrum, pitch, start, attack, last_onset + attack) >= s.repluck_rise_db


def stopped_and_plucked_again(level_db: np.ndarray, start: int, last_onset: int, attack: int,
                              s: HearingSettings) -> bool:
    """Whether the sound (``level_db``, dBFS per frame) at onset frame ``start`` is a ringing
    string stopped and plucked again more softly: at the onset it lies ``s.repluck_decayed_db``
    under the last note's attack peak (``attack`` frames from ``last_onset``), it fell
    ``s.repluck_falling_db`` over the 6 frames before, and it falls ``s.repluck_stop_db`` from the
    frame before the onset within ``attack`` frames after it (its level does not rise: the new
    note sounds under the old one, which the onset stopped). The onset's flux peak is the only
    sign of the new pluck; a held note (no decay before) or a sound that rises or holds after
    the onset is not one."""
    if start < 6 or last_onset + attack >= start:
        return False
    peak = float(level_db[last_onset:last_onset + attack].max())
    return (peak - float(level_db[start]) >= s.repluck_decayed_db
            and float(level_db[start - 6] - level_db[start]) >= s.repluck_falling_db
            and float(level_db[start - 1] - level_db[start:start + attack].min()) >= s.repluck_stop_db)


def replucked_under_others(short: tuple[np.ndarray, np.ndarray], pitch: int, start: int,
                           attack: int, notes: Sequence[NoteEvent], s: HearingSettings) -> bool:
    """Whether onset frame ``start`` is a string of ``pitch``, heard before among ``notes`` (so
    ringing still), stopped and plucked again: its fundamental in the short spectrogram
    ``short`` (``(S, freqs_hz)``, the long one's frames) fell ``s.string_repluck_dip_db`` from
    its highest over the 6 frames before to its lowest within 3 frames of the onset, and rose
    ``s.string_repluck_rise_db`` from there within ``attack`` frames."""
    if start < 6 or not any(n.pitch == pitch for n in notes):
        return False
    fundamental = partials_db(short, pitch, 1)
    lo, hi = start - 3, min(len(fundamental), start + 4)
    dip = lo + int(np.argmin(fundamental[lo:hi]))
    before = float(fundamental[start - 6:start - 2].max())
    after = float(fundamental[dip:min(len(fundamental), dip + attack)].max())
    low = float(fundamental[dip])
    return before - low >= s.string_repluck_dip_db and after - low >= s.string_repluck_rise_db


def fundamental_rise_db(spectrum: tuple[np.ndarray, np.ndarray], pitch: float, start: int,
                        frames: int, earliest: int = 0) -> float:
    """How far (dB) the fundamental of ``pitch`` rose from its lowest over the ``frames`` frames
    before onset frame ``start`` (none before frame ``earliest``) to its highest over the
    ``frames`` frames from it; 0 if there is no frame to look back on."""
    lo = max(0, earliest, start - frames)
    if lo > start:
        return 0.0
    fundamental = partials_db(spectrum, pitch, 1)
    return float(fundamental[start:start + frames].max() - fundamental[lo:start + 1].min())


def jump(level_db: np.ndarray, frame: int, n: int, frames: int = 3) -> float:
    """Rise of the level in dB over the ``frames`` frames after ``frame``."""
    return float(level_db[min(frame + frames, n - 1)] - level_db[frame])


def partials_db(spectrum: tuple[np.ndarray, np.ndarray], pitch: float,
                n_partials: int = 3, first: int = 1) -> np.ndarray:
    """Per frame, the level in dB of ``n_partials`` harmonics of a MIDI pitch from harmonic
    number ``first`` on (the largest bin within a quarter tone of each) in a magnitude
    spectrogram ``(S, freqs_hz)``; -120 dB where there is nothing."""
    return 10.0 * np.log10(np.maximum(partials_power(spectrum, pitch, n_partials, first), 1e-12))


def partials_power(spectrum: tuple[np.ndarray, np.ndarray], pitch: float,
                   n_partials: int = 3, first: int = 1) -> np.ndarray:
    """Per frame, the summed power (squared magnitude) of ``n_partials`` harmonics of a MIDI
    pitch from harmonic ``first`` on: the largest bin of each :func:`quarter_tone_band`."""
    S, freqs = spectrum
    f0 = midi_to_hz(pitch)
    total = np.zeros(S.shape[1])
    for k in range(first, first + n_partials):
        band = quarter_tone_slice(freqs, k * f0)
        if band.stop > band.start:
            total += S[band].max(axis=0) ** 2
    return total


def quarter_tone_band(freqs: np.ndarray, hz: float) -> np.ndarray:
    """Which of ``freqs`` (Hz) lie within a quarter tone of ``hz``."""
    return (freqs >= hz * 2 ** (-1 / 24)) & (freqs <= hz * 2 ** (1 / 24))


def quarter_tone_slice(freqs: np.ndarray, hz: float) -> slice:
    """The bins of ``freqs`` (Hz, ascending) within a quarter tone of ``hz``, as a slice: the
    bins of :func:`quarter_tone_band`, read from a spectrogram as a view, not a copy."""
    return slice(int(np.searchsorted(freqs, hz * 2 ** (-1 / 24), "left")),
                 int(np.searchsorted(freqs, hz * 2 ** (1 / 24), "right")))


def own_partials_db(spectrum: tuple[np.ndarray, np.ndarray], pitch: float, other: float,
                    n_partials: int = 3) -> np.ndarray | None:
    """Per frame, the level in dB of the first ``n_partials`` harmonics (of the first six) of MIDI
    ``pitch`` that are not within a quarter tone of a harmonic (1-12) of MIDI ``other`` (a note
    sounding before it): where the new note's own sound rises. None if it has none of its own."""
    if not np.isfinite(other):
        return partials_db(spectrum, pitch, n_partials)
    f0, g0 = midi_to_hz(pitch), midi_to_hz(other)
    S, freqs = spectrum
    total, used = np.zeros(S.shape[1]), 0
    for k in range(1, 7):
        j = max(1, int(round(k * f0 / g0)))
        if j <= 12 and abs(12.0 * np.log2(k * f0 / (j * g0))) < 0.5:
            continue
        band = quarter_tone_slice(freqs, k * f0)
        if band.stop <= band.start:
            break
        total += S[band].max(axis=0) ** 2
        used += 1
        if used == n_partials:
            break
    return 10.0 * np.log10(np.maximum(total, 1e-12)) if used else None


def after_old_notes_peak(spectrum: tuple[np.ndarray, np.ndarray], new: float, old: float,
                         own: np.ndarray, settled: float, first: int, last: int,
                         s: HearingSettings) -> int:
    """Where, from frame ``first`` to ``last`` (inclusive), the own partials of the note heard
    before (MIDI ``old``, those not shared with MIDI ``new``: :func:`own_partials_db`) peak, if
    ``new`` is a semitone from ``old``, that peak is at least the new note's ``settled`` level
    (dB; the old note is the louder, so its skirt fills the new semitone's band), and there the
    new note's own partials (``own``, dB per frame) are still ``s.legato_rise_db`` below it (the
    new note has not risen yet); else ``first``. Such a legato note does not begin before the
    louder note it follows gives way. (Development renders, session 18: where the old note is
    the softer one, or the new note already sounds at that peak, the peak is no bound: a flute 87
    after a pp 88 was put 69 ms late, a violin 77 heard twice.)"""
    if not (np.isfinite(old) and np.isfinite(new)) or abs(new - old) != 1 or last < first:
        return first
    old_own = own_partials_db(spectrum, old, new)
    if old_own is None:
        return first
    peak = first + int(np.argmax(old_own[first:last + 1]))
    if old_own[peak] < settled or own[peak] > settled - s.legato_rise_db:
        return first
    return peak


def legato_rise_level(spectrum: tuple[np.ndarray, np.ndarray], new_pitch: float, heard: float,
                      old_pitch: float, s: HearingSettings) -> np.ndarray:
    """Per frame, the level in dB on which a pitch change without an attack must show that a new
    note rose (``s.legato_rise_db``): the first three partials of ``new_pitch`` (the median
    fractional MIDI pitch pYIN heard after the change), or, with ``s.legato_own_rise``, the
    first three partials of the semitone pYIN changed to (``heard``, fractional MIDI, rounded)
    that no harmonic of the note heard before (MIDI ``old_pitch``) shares (:func:`own_partials_db`).
    A soft legato note a fourth above a louder one fading shares its partials (F5 after C5:
    2093 Hz), and pYIN first hears a semitone step as the mixture between the two (72.5): those
    partials fall with the old note while the new note's own rise."""
    if s.legato_own_rise and np.isfinite(heard) and not is_harmonic_of(old_pitch, float(np.round(heard))):
        own = own_partials_db(spectrum, float(np.round(heard)), old_pitch)
        if own is not None:
            return own
    return partials_db(spectrum, new_pitch)


def is_harmonic_of(pitch: float, fundamental: float, highest: int = 6) -> bool:
    """Whether MIDI ``pitch`` is within a quarter tone of partial 2 to ``highest`` of MIDI
    ``fundamental`` (an octave, a twelfth, two octaves ... above it). False for a nan."""
    if not (np.isfinite(pitch) and np.isfinite(fundamental)):
        return False
    return any(abs(pitch - fundamental - 12.0 * np.log2(k)) < 0.5 for k in range(2, highest + 1))


def legato_leak_of_old_note(spectrum: tuple[np.ndarray, np.ndarray], heard: float, old_pitch: float,
                            frame: int, settle: int, s: HearingSettings) -> bool:
    """Whether a pitch change without an attack, to the semitone of ``heard`` (fractional MIDI,
    rounded) at ``frame``, is only the note heard before (MIDI ``old_pitch``) leaking into that
    semitone: the new semitone's own partials (those the old note does not share), at their
    highest over the ``settle`` frames from ``frame``, lie more than ``s.legato_own_below_db``
    below the old note's own partials at ``frame``. A struck note decaying that pYIN hears sharp
    (a marimba 63 heard at 63.5-63.8) shows such a "change"; its own partials' skirt in the next
    semitone ripples as it decays, so the rise alone lets it through. False where either note
    has no partials of its own (an octave or a twelfth apart)."""
    if not (np.isfinite(heard) and np.isfinite(old_pitch)):
        return False
    new = float(np.round(heard))
    own_new = own_partials_db(spectrum, new, old_pitch)
    own_old = own_partials_db(spectrum, old_pitch, new)
    if own_new is None or own_old is None:
        return False
    settled = float(own_new[frame:frame + max(1, settle)].max())
    return settled < float(own_old[frame]) - s.legato_own_below_db


def unheard_before(midi: np.ndarray, frame: int) -> int:
    """How many frames just before ``frame`` have no pitch (nan: unvoiced, or too quiet)."""
    count = 0
    while frame - count - 1 >= 0 and not np.isfinite(midi[frame - count - 1]):
        count += 1
    return count


def pitch_changes(midi: np.ndarray, min_frames: int) -> list[int]:
    """Frames at which the rounded pitch track changes to another pitch that then holds for at
    least ``min_frames`` frames (legato notes without a new attack)."""
    rounded = np.where(np.isfinite(midi), np.round(np.nan_to_num(midi)), np.nan)
    changes, current, run_pitch, run_start, run = [], np.nan, np.nan, 0, 0
    for i, p in enumerate(rounded):
        if not np.isfinite(p):
            run = 0
            continue
        if p == run_pitch:
            run += 1
        else:
            run_pitch, run_start, run = p, i, 1
        if run == min_frames and run_pitch != current:
            if np.isfinite(current):
                changes.append(run_start)
            current = run_pitch
    return changes


def velocity_from_db(level_db: float, velocity_127_db: float = VELOCITY_127_DBFS) -> float:
    """MIDI velocity (1-127) of an attack level in dBFS, by the GM curve 40 log10(v / 127) dB."""
    return float(np.clip(127.0 * 10.0 ** ((level_db - velocity_127_db) / 40.0), 1.0, 127.0))


def plot_transcription(audio: Audio, score: Score, path: str | Path) -> Path:
    """Write a PNG: the recording's constant-Q spectrogram with the heard notes drawn on it."""
    import warnings

    import librosa
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from musician.audio_io import atomic_write

    y = np.asarray(audio.samples, np.float32)
    if audio.sample_rate != ANALYSIS_RATE_HZ:
        y = librosa.resample(y, orig_sr=audio.sample_rate, target_sr=ANALYSIS_RATE_HZ)
    hop, low = 256, 24  # C1
    with warnings.catch_warnings():  # a short recording: librosa warns that n_fft exceeds it
        warnings.filterwarnings("ignore", message=r"n_fft=\d+ is too large", category=UserWarning)
        C = np.abs(librosa.cqt(y, sr=ANALYSIS_RATE_HZ, hop_length=hop,
                               fmin=librosa.midi_to_hz(low), n_bins=84))
    db = librosa.amplitude_to_db(C, ref=np.max)
    fig, ax = plt.subplots(figsize=(max(6.0, audio.duration_s * 0.8), 4.0))
    ax.imshow(db, origin="lower", aspect="auto", cmap="magma", vmin=-80, vmax=0,
              extent=(0, db.shape[1] * hop / ANALYSIS_RATE_HZ, low - 0.5, low + 83.5))
    for note in score:
        if note.pitch is not None:
            ax.add_patch(plt.Rectangle((note.onset_s, note.pitch - 0.5), max(note.duration_s, 0.03),
                                       1.0, fill=False, edgecolor="cyan", linewidth=1.2))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("MIDI pitch")
    ax.set_title(f"{len(score)} heard notes")
    fig.tight_layout()
    target = atomic_write(Path(path), lambda tmp: fig.savefig(str(tmp), format="png", dpi=100))
    plt.close(fig)
    return target
