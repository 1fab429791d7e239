"""musician.hearing against what a robot's recordings hold besides its notes (issue 13): knocks of
the room, and strings nobody damped ringing under the next note.

Figures (note F1, 50 ms, before -> after the knock, stale and legato gates of hearing.py):
piano/koto melodies with six knocks, three seeds: 0.81/0.82/0.81 -> 0.97/0.94/0.91 (piano),
0.78/0.77/0.84 -> 0.90/0.91/0.97 (koto); the guzheng's own audio model, strings left ringing:
0.83 -> 0.93 (piano melody), 0.75 -> 0.86 (koto melody; its soft re-plucks of a string still
ringing are missed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musician.audio_io import read_audio, read_score
from musician.hearing import HearingSettings, transcribe
from musician.matching import transcription_f1
from musician.types import Audio, NoteEvent, Score, midi_to_hz

FIXTURES = Path(__file__).parent / "fixtures" / "cross_instrument"
MELODIES = ("piano_f_pentatonic", "koto_c_pentatonic")


def with_knocks(audio: Audio, rng: np.random.Generator, count: int = 6) -> tuple[Audio, list[float]]:
    """``audio`` with ``count`` knocks of a room (a decaying sinusoid of random pitch, 80-1500 Hz,
    20-120 ms, in a 10 ms click), each as loud as twice the recording's RMS; their times (s)."""
    y = np.asarray(audio.samples, np.float64).copy()
    sr = audio.sample_rate
    amp = 2.0 * np.sqrt(np.mean(y ** 2)) * np.sqrt(2.0)
    times = []
    for _ in range(count):
        start = int(rng.integers(int(0.3 * sr), len(y) - int(0.3 * sr)))
        t = np.arange(int(0.25 * sr)) / sr
        burst = np.sin(2 * np.pi * rng.uniform(80.0, 1500.0) * t) * np.exp(-t / rng.uniform(0.02, 0.12))
        y[start:start + len(t)] += amp * (burst + 0.3 * rng.standard_normal(len(t)) * np.exp(-t / 0.01))
        times.append(start / sr)
    return Audio(y.astype(np.float32), sr), times


def joined(scores: list[Score], gap_s: float = 100.0) -> Score:
    """Scores one after another, ``gap_s`` apart (one F1 over all)."""
    return Score(tuple(NoteEvent(n.onset_s + k * gap_s, n.pitch, n.velocity, n.duration_s)
                       for k, score in enumerate(scores) for n in score))


def test_room_knocks_are_not_heard_as_notes():
    truths, heard = [], []
    for stem in MELODIES:
        audio, truth = read_audio(FIXTURES / f"{stem}.flac"), read_score(FIXTURES / f"{stem}.mid")
        for seed in range(3):
            knocked, _ = with_knocks(audio, np.random.default_rng(seed))
            truths.append(truth)
            heard.append(transcribe(knocked))
    f1 = transcription_f1(joined(truths), joined(heard))
    assert f1 >= 0.9, f"note F1 {f1:.3f} with knocks (0.81 before the knock gates)"


def test_strings_left_ringing_under_the_next_note_are_not_heard_again():
    pytest.importorskip("pybullet")
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument

    instrument = GuzhengInstrument(GuzhengConfig())  # its render: no room, no damping touch
    truths, heard = [], []
    for stem, shift in zip(MELODIES, (-3, 2)):  # onto the guzheng's D-major pentatonic
        truth = Score(tuple(NoteEvent(n.onset_s, n.pitch + shift, n.velocity, n.duration_s)
                            for n in read_score(FIXTURES / f"{stem}.mid")))
        truths.append(truth)
        heard.append(transcribe(instrument.render(truth, np.random.default_rng(0))))
    f1 = transcription_f1(joined(truths), joined(heard))
    assert f1 >= 0.87, f"note F1 {f1:.3f} on ringing guzheng strings (0.79 before the gates)"


def test_own_loudness_is_not_raised_by_strings_still_ringing():
    pytest.importorskip("pybullet")
    from scipy.stats import spearmanr

    from musician.hearing import HearingSettings
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument

    truth = Score(tuple(NoteEvent(n.onset_s, n.pitch - 3, n.velocity, n.duration_s)
                        for n in read_score(FIXTURES / "piano_f_pentatonic.mid")))
    audio = GuzhengInstrument(GuzhengConfig()).render(truth, np.random.default_rng(0))
    rho = {}
    for own in (False, True):
        heard = transcribe(audio, HearingSettings(own_loudness=own))
        pairs = [(r, h) for r in truth for h in heard
                 if h.pitch == r.pitch and abs(h.onset_s - r.onset_s) <= 0.05]
        assert len(pairs) >= 12
        rho[own] = spearmanr([r.velocity for r, _ in pairs], [h.loudness_db for _, h in pairs]).statistic
    # measured: 0.78 from the whole mixture's level, 0.98 from the note's own partials
    assert rho[True] >= 0.95 and rho[True] > rho[False] + 0.1, rho


def test_a_slow_attack_begins_where_its_level_starts_rising():
    """The onset rule of session 7, on a constructed level: a repeated blown note begins at its
    level's dip (not where the onset detector's 50 ms backtracking stops), never from silence."""
    from musician.hearing import rise_start

    dip_then_swell = np.array([-20.0, -24, -30, -38, -40, -38, -35, -31, -28, -25, -22, -20])
    assert rise_start(dip_then_swell, 8, 0, -90.0) == 4  # back to the dip, frame 4
    assert rise_start(dip_then_swell, 8, 6, -90.0) == 6  # never before the earliest frame
    from_silence = np.array([-95.0, -94, -93, -92, -60, -40])
    assert rise_start(from_silence, 5, 0, -90.0) == 4  # silence's creep is not the attack


def test_a_decaying_note_struck_again_100_ms_later_is_heard_twice():
    """A fast repeated note (a sixteenth at 150 BPM) over the first strike's slow decay is two
    notes, at the loudness of the first or louder (session 7's withdrawn still-rising rule, read on
    the 186 ms window, heard it as one)."""
    from musician.hearing import transcribe

    sr = 44100
    t = np.arange(int(1.2 * sr)) / sr
    tone = sum(np.sin(2 * np.pi * k * 440.0 * t) / k for k in (1, 2, 3, 4))
    for gain in (1.0, 2.0):
        envelope = (np.exp(-np.clip(t - 0.3, 0, None) / 0.6) * (t >= 0.3)
                    + gain * np.exp(-np.clip(t - 0.4, 0, None) / 0.6) * (t >= 0.4))
        y = (0.2 * envelope * tone).astype(np.float32)
        notes = transcribe(Audio(y, sr)).notes
        onsets = [round(n.onset_s, 2) for n in notes if n.pitch == 69]
        assert len(onsets) == 2 and abs(onsets[0] - 0.3) < 0.05 and abs(onsets[1] - 0.4) < 0.05, \
            (gain, [(n.onset_s, n.pitch) for n in notes])


def test_a_heard_pitch_is_checked_against_the_fundamental_in_the_spectrum():
    """Session 8's pitch check, on constructed spectra (4 frames before the onset, 4 from its
    attack peak): pYIN's period doubling (the heard C6's band 43 dB under a C7 that rose, or, a C7
    struck again while ringing, under one that did not rise while nothing rose at C6) is heard as
    C7; a pitch pulled a semitone off by a bar's partials takes the neighbour whose fundamental is
    there; a real note with a weak fundamental stays, and so does a soft note whose fundamental
    rose under a louder octave ringing on from before (which did not rise)."""
    from musician.hearing import HearingSettings, pitch_with_its_fundamental
    from musician.types import midi_to_hz

    freqs = np.linspace(0.0, 11025.0, 2049)

    def spectrum(*peaks: tuple[int, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """Peaks (MIDI pitch, dB before the onset, dB from the attack peak) over a -80 dB floor."""
        S = np.full((len(freqs), 8), 1e-4)
        for pitch, before, after in peaks:
            row = int(np.argmin(np.abs(freqs - midi_to_hz(pitch))))
            S[row, :4], S[row, 4:] = 10 ** (before / 20), 10 ** (after / 20)
        return S, freqs

    s = HearingSettings()
    start = top = 4
    # period doubling: C6 43 dB under C7 (not an empty band: a threshold above 43 dB fails)
    assert pitch_with_its_fundamental(spectrum((96, -80.0, 28.0), (84, -80.0, -15.0)), 84, start, top, s) == 96
    # the same C7 struck again while it rings: its fundamental does not rise, nor does C6's
    assert pitch_with_its_fundamental(spectrum((96, 30.0, 28.0), (84, -16.0, -15.0)), 84, start, top, s) == 96
    # a soft A3 (its fundamental rose 45 dB) under an A4 45 dB louder ringing on: A3 stays
    assert pitch_with_its_fundamental(spectrum((69, 42.0, 40.0), (57, -50.0, -5.0)), 57, start, top, s) == 57
    assert pitch_with_its_fundamental(spectrum((70, -80.0, 28.0), (69, -80.0, 11.0)), 69, start, top, s) == 70
    # a low string's fundamental 15 dB under its octave: the note heard is kept
    assert pitch_with_its_fundamental(spectrum((48, -80.0, 10.0), (60, -80.0, 25.0)), 48, start, top, s) == 48
    assert pitch_with_its_fundamental(spectrum((69, -80.0, 20.0), (70, -80.0, 25.0)), 69, start, top, s) == 69


def ringing_pair(first: int, second: int, softer_db: float, sr: int = 22050) -> Audio:
    """A plucked tone at MIDI ``first`` (6 harmonics of amplitude 1/k, partial k decaying with
    tau 1.5/k s) from 0.3 s, left ringing, and the same tone at ``second``, ``softer_db`` softer,
    from 0.9 s; 2.6 s with noise at -80 dB."""
    t = np.arange(int(2.6 * sr)) / sr

    def pluck(pitch: int, t0: float, amplitude: float) -> np.ndarray:
        f0, tt = midi_to_hz(pitch), np.clip(t - t0, 0.0, None)
        y = sum(np.sin(2 * np.pi * k * f0 * tt) / k * np.exp(-tt * k / 1.5) for k in range(1, 7))
        return amplitude * y * (t >= t0) * np.minimum(1.0, tt / 0.003)

    y = pluck(first, 0.3, 0.3) + pluck(second, 0.9, 0.3 * 10 ** (-softer_db / 20)) \
        + 1e-4 * np.random.default_rng(0).standard_normal(len(t))
    return Audio(y.astype(np.float32), sr)


@pytest.mark.parametrize("first, softer_db", [(69, 30.0), (69, 40.0), (62, 40.0)])
def test_a_soft_note_an_octave_under_a_louder_one_still_ringing_is_heard(first, softer_db):
    """A note an octave under a louder one still ringing has its partials 2, 4, 6 on that note's
    harmonics and a fundamental 40 dB or more under that note's: it is a new note (its own
    fundamental rose), not pYIN's period doubling nor the ringing note going on. (Session 8's
    rules lost it; an octave ABOVE a ringing note, all of whose partials lie on its harmonics, is
    not heard even at equal level: not claimed here.)"""
    notes = transcribe(ringing_pair(first, first - 12, softer_db)).notes
    heard = [(round(n.onset_s, 2), n.pitch) for n in notes]
    assert len(notes) == 2 and notes[0].pitch == first and abs(notes[0].onset_s - 0.3) < 0.05, heard
    assert notes[1].pitch == first - 12 and abs(notes[1].onset_s - 0.9) < 0.05, heard


def test_the_noise_floor_coming_on_at_the_file_start_is_not_a_note():
    """A robot's microphone: noise with a fan's hum from the first sample, then a note. The hum
    (G#2, 104 Hz, about 35 dB under the note, as in the guzheng's takes: -46.8 dBFS) is heard by
    pYIN at 0.00 s but never rises out of the recording's noise floor: no note there. The same
    hum with a real note under it from the file start is still that note (heard first)."""
    sr = 44100
    rng = np.random.default_rng(3)
    t = np.arange(int(2.0 * sr)) / sr
    floor = 0.004 * rng.standard_normal(len(t)) + 0.006 * np.sin(2 * np.pi * 103.8 * t)
    tone = sum(np.sin(2 * np.pi * k * 440.0 * t) / k for k in (1, 2, 3, 4))
    for begins_s in (0.5, 0.0):
        envelope = np.exp(-np.clip(t - begins_s, 0, None) / 0.5) * (t >= begins_s)
        y = (floor + 0.3 * envelope * tone).astype(np.float32)
        notes = transcribe(Audio(y, sr)).notes
        heard = [(n.pitch, round(n.onset_s, 1)) for n in notes]
        assert heard[:1] == [(69, begins_s)] and (begins_s == 0.0 or len(heard) == 1), \
            (begins_s, [(n.onset_s, n.pitch, n.loudness_db) for n in notes])


def test_a_soft_swell_begins_where_its_partials_began_rising():
    """Session 8's second onset rule, on a constructed short-window spectrum: a note whose
    partials swell 8 dB a frame for 7 frames begins where the swell began (not 50 ms later, where
    it was last 20 dB below its peak); a one-frame dip before a pluck moves nothing."""
    from musician.hearing import HearingSettings, swell_start
    from musician.types import midi_to_hz

    freqs = np.linspace(0.0, 11025.0, 513)
    frame_s = 256 / 22050

    def short(levels_db: list[float]) -> tuple[np.ndarray, np.ndarray]:
        S = np.full((len(freqs), len(levels_db)), 1e-6)
        for k in (1, 2, 3):
            S[int(np.argmin(np.abs(freqs - k * midi_to_hz(81)))), :] = 10 ** (np.array(levels_db) / 20)
        return S, freqs

    s = HearingSettings()
    swell = [-60.0] * 15 + [-56.0, -48, -40, -32, -24, -16, -8] + [0.0] * 10
    assert swell_start(short(swell), 81, np.nan, 24, 24, 1, frame_s, s) == 14
    # (session 9: also when the onset detector's onset is the frame after the last one 20 dB
    # below: a soft flute note was heard 46 ms late there)
    assert swell_start(short(swell), 81, np.nan, 20, 22, 1, frame_s, s) == 14
    pluck = [-10.0] * 20 + [-40.0] + [0.0] * 10
    assert swell_start(short(pluck), 81, np.nan, 22, 22, 1, frame_s, s) == 21
    assert swell_start(short(pluck), 81, np.nan, 21, 22, 1, frame_s, s) == 21


def test_a_new_note_heard_as_a_dyads_common_subharmonic_is_the_partial_that_rose():
    """Session 8's dyad rule, on constructed spectra: D2 heard where only D4 (still ringing) and
    F#4 (rising 20 dB) sound, nothing at D2, D3, A3, is F#4; a D2 heard with its own low partials
    stays D2, and so does one where nothing rose (only strings still ringing)."""
    from musician.hearing import HearingSettings, dyad_note_heard_as_subharmonic
    from musician.types import midi_to_hz

    freqs = np.linspace(0.0, 11025.0, 2049)

    def spectrum(before: dict[int, float], after: dict[int, float]) -> tuple[np.ndarray, np.ndarray]:
        S = np.full((len(freqs), 8), 1e-4)
        for frames, peaks in ((slice(0, 4), before), (slice(4, 8), after)):
            for pitch, db in peaks.items():
                S[int(np.argmin(np.abs(freqs - midi_to_hz(pitch)))), frames] = 10 ** (db / 20)
        return S, freqs

    s = HearingSettings()
    ringing = {62: 30.0}
    assert dyad_note_heard_as_subharmonic(spectrum(ringing, {62: 30.0, 66: 32.0}), 38, 4, 4, s) == 66
    own_low = {38: 20.0, 50: 15.0, 62: 30.0, 66: 32.0}
    assert dyad_note_heard_as_subharmonic(spectrum(ringing, own_low), 38, 4, 4, s) == 38
    assert dyad_note_heard_as_subharmonic(spectrum({62: 30.0, 66: 32.0}, {62: 30.0, 66: 32.0}),
                                          38, 4, 4, s) == 38


@pytest.mark.parametrize("softer_db", [15.0, 20.0])
def test_a_held_note_blown_again_softer_out_of_its_own_release_is_heard_twice(softer_db):
    """A held A5 (blown: 30 ms attack) released at 1.0 s (tau 15 ms) and blown again at the same
    pitch 0.1 s later, ``softer_db`` softer (50 ms attack), with no silence between: pYIN hears
    A5 throughout and the flux peak is weak, but the level rises out of the release's dip, so the
    second note is heard (session 9's ``repeat_rise_db``; before it, one note)."""
    sr = 44100
    t = np.arange(int(2.0 * sr)) / sr
    tone = sum(np.sin(2 * np.pi * k * 880.0 * t) / k for k in (1, 2, 3))
    first = np.clip((t - 0.3) / 0.03, 0, 1) * np.where(t < 1.0, 1.0, np.exp(-(t - 1.0) / 0.015))
    again = 10 ** (-softer_db / 20) * np.clip((t - 1.1) / 0.05, 0, 1) \
        * np.where(t < 1.6, 1.0, np.exp(-(t - 1.6) / 0.015))
    y = 0.3 * (first + again) * tone + 1e-5 * np.random.default_rng(0).standard_normal(len(t))
    notes = transcribe(Audio(y.astype(np.float32), sr)).notes
    heard = [(round(n.onset_s, 3), n.pitch) for n in notes]
    assert len(notes) == 2 and all(n.pitch == 81 for n in notes), heard
    assert abs(notes[0].onset_s - 0.3) < 0.05 and abs(notes[1].onset_s - 1.1) < 0.05, heard


@pytest.mark.parametrize("seed", [0, 1])
def test_knocks_over_the_guzhengs_ringing_strings_add_no_note(seed):
    """Seed 1: a knock dying 30 dB faster than the strings, whose click lifts its harmonic bands
    over 6 dB, was heard as a note (68, 31 ms before it) before ``fast_knock_decay_db``. Seed 0:
    the long window saw a knock's attack 82 ms early, at a weak onset with no level rise of its
    own, and heard a note there (55) before ``early_attack_s``."""
    pytest.importorskip("pybullet")
    from musician.melody import match_notes
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument

    truth = Score(tuple(NoteEvent(n.onset_s, n.pitch + 2, n.velocity, n.duration_s)
                        for n in read_score(FIXTURES / "koto_c_pentatonic.mid")))
    audio = GuzhengInstrument(GuzhengConfig()).render(truth, np.random.default_rng(0))
    knocked, _ = with_knocks(audio, np.random.default_rng(seed))
    heard = transcribe(knocked)
    matched = {j for _, j in match_notes(truth, heard)}
    extra = [(round(n.onset_s, 3), n.pitch) for j, n in enumerate(heard) if j not in matched]
    assert extra == [], f"notes heard where only a knock sounded: {extra}"


# a development melody (scripts/render_cross_instrument_fixtures.melody, seed 62, A pentatonic,
# shifted +5 onto the guzheng's scale): (onset s, pitch, velocity, duration s)
DEV_MELODY = ((0.499, 76, 56, 0.51), (1.099, 71, 74, 0.766), (1.999, 74, 38, 1.02),
              (3.199, 71, 96, 0.766), (4.099, 76, 120, 1.02), (5.299, 74, 20, 1.02),
              (6.499, 76, 38, 0.51), (7.099, 81, 20, 0.766), (7.999, 78, 38, 0.51),
              (8.599, 76, 20, 0.51), (9.199, 81, 56, 0.51), (9.799, 83, 56, 0.766),
              (10.699, 86, 74, 1.02), (11.899, 83, 120, 0.51), (12.499, 86, 38, 0.51),
              (13.099, 83, 20, 0.766))


def test_a_string_plucked_again_softly_under_louder_ones_still_ringing_is_heard():
    """The pp D5 at 5.3 s, after the ff E5: the mixture's level does not move at its attack,
    its own fundamental rises 44 dB. Before ``repluck_rise_db`` it was joined to the D5 heard
    before (and with that attack seen early, ``early_attack_s``, as an extra D#5 before it)."""
    pytest.importorskip("pybullet")
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument

    truth = Score(tuple(NoteEvent(t, p, v, d) for t, p, v, d in DEV_MELODY))
    audio = GuzhengInstrument(GuzhengConfig()).render(truth, np.random.default_rng(0))
    knocked, _ = with_knocks(audio, np.random.default_rng(101))
    heard = [(round(n.onset_s, 2), n.pitch) for n in transcribe(knocked) if 5.0 <= n.onset_s <= 5.6]
    assert [p for _, p in heard] == [74] and abs(heard[0][0] - 5.3) <= 0.05, heard


def test_a_soft_note_over_a_louder_string_still_ringing_is_heard_softer_than_a_louder_one():
    """A loud E4 left ringing, a soft A4 plucked over it 0.6 s later and, once the E4 has died
    down, a B4 plucked 10 dB louder than that A4: the A4 is heard softer than the B4. From the
    whole mixture's level (the E4 still ringing) the A4 is heard about 4 dB louder than the B4."""
    sr = 22050
    t = np.arange(int(5.0 * sr)) / sr

    def pluck(pitch: int, t0: float, amplitude: float) -> np.ndarray:
        f0, tt = midi_to_hz(pitch), np.clip(t - t0, 0.0, None)
        y = sum(np.sin(2 * np.pi * k * f0 * tt) / k * np.exp(-tt * k / 1.5) for k in range(1, 7))
        return amplitude * y * (t >= t0) * np.minimum(1.0, tt / 0.003)

    y = pluck(64, 0.3, 0.5) + pluck(69, 0.9, 0.06) + pluck(71, 3.9, 0.19) \
        + 1e-4 * np.random.default_rng(0).standard_normal(len(t))
    heard = transcribe(Audio(y.astype(np.float32), sr))
    assert [n.pitch for n in heard] == [64, 69, 71]
    soft, loud = heard[1], heard[2]
    assert soft.loudness_db < loud.loudness_db - 5.0, (soft.loudness_db, loud.loudness_db)
    assert soft.velocity < loud.velocity


def test_a_violin_bowed_again_at_the_same_pitch_after_its_level_dipped_is_heard_twice():
    """A development render's violin (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    an E6 (88) at 0.1 s, bowed again at 1.1 s at pp after its level fell about 20 dB, rising only
    about 4 dB. Its attack is too small to be a new note by level alone; the dip into it makes it
    one (``repeat_dip_db``; without that rule the two E6 are heard as one)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "violin_bow_change.flac")
    notes = [n for n in transcribe(audio).notes if n.pitch == 88]
    heard = [(round(n.onset_s, 3), n.pitch) for n in notes]
    assert [min(abs(n.onset_s - t) for n in notes) < 0.05 for t in (0.1, 1.1, 1.6)] == [True] * 3, heard
    assert len(notes) == 3, heard


def test_a_held_flutes_vibrato_leaking_into_the_semitone_above_is_not_a_note():
    """A development render's flute (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    an E6 (88) held from 0.42 s, whose vibrato makes a flux peak at 0.65 s with no level rise.
    The partials of the F6 above (89) rise there only by the 88's leak, 42 dB below the sound, so
    no F6 is heard (``faint_masked_db``; without it, an 89 at 0.65 s)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "flute_vibrato_leak.flac")
    heard = [(round(n.onset_s, 3), n.pitch) for n in transcribe(audio).notes]
    assert not [h for h in heard if h[1] == 89], heard
    assert [p for t, p in heard if abs(t - 0.424) < 0.05] == [88], heard


def test_a_pure_room_knock_heard_an_octave_under_its_tone_is_not_a_note():
    """A guzheng robot's recording (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``): a
    room knock at 0.34 s, a pure 1.4 kHz tone (F6, no partials) dying in about 33 ms, then the
    melody's D5 at 0.46 s, B4 and D5. pYIN names the knock F5, an octave under its tone, which
    then lies in F5's second-harmonic band and reads as harmonics; at its own tone it has none
    and dies 50 dB in 0.25 s, so it is no note (``knock_tone``; without it, a 77 at 0.34 s)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "guzheng_room_knock.flac")
    heard = [(round(n.onset_s, 3), n.pitch) for n in transcribe(audio).notes]
    assert [p for t, p in heard if t < 1.8] == [74, 71, 74], heard
    assert abs(heard[0][0] - 0.46) < 0.05, heard


def test_a_soft_note_growing_under_a_louder_ones_release_is_heard():
    """A development render's violin (the first 6.65 s, see
    ``fixtures/hearing_excerpts/PROVENANCE.md``): a pp F#5 (78, v17) at 5.955 s grows under the
    release of a G#5 (80, v97) bowed at 4.86 s. Its flux peak is too slow to confirm as a weak
    onset and pYIN keeps hearing the 80, but its own fundamental rises about 30 dB: the
    soft-onset rule (``faint_onset_threshold``: on by default from session 14 at the weak
    onsets' 0.015, or session 11's 0.002, see its docstring; ``soft_onset_rise_db``) hears it on
    time; with the rule off it is missed. Every other note is heard on time either way, and
    neither way hears an extra note."""
    from musician.hearing import HearingSettings

    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "violin_soft_under_release.flac")
    truth = [(0.501, 66), (0.774, 73), (1.864, 78), (2.41, 76), (3.501, 78), (4.592, 75),
             (4.864, 80), (5.955, 78), (6.23, 82)]  # PROVENANCE.md: all nine, the 82 cut short

    def heard(settings: HearingSettings) -> list[tuple[float, int]]:
        """Each heard note as the true note it matches (onset within 50 ms, same pitch), or
        itself when it matches none (an extra note)."""
        out = []
        for n in transcribe(audio, settings).notes:
            match = [(t, p) for t, p in truth if p == n.pitch and abs(n.onset_s - t) <= 0.05]
            out.append(match[0] if match else (round(n.onset_s, 3), n.pitch))
        return out

    assert heard(HearingSettings()) == truth  # nothing missed or extra
    assert heard(HearingSettings(faint_onset_threshold=0.002)) == truth
    assert heard(HearingSettings(faint_onset_threshold=0.0)) == [n for n in truth if n != (5.955, 78)]


def test_a_soft_note_after_a_glide_through_the_semitone_between_is_heard():
    """A development render's flute (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``): an
    ff Bb4 (70) at 0.5 s, then a pp Ab4 (68) at 1.0 s with no onset of its own, into which pYIN
    glides through A4 (69). The A4 is no note; the Ab4 is searched for back across it and heard,
    and the Bb4 keeps its pitch (before session 12: one note, heard as 69)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "flute_glide_after_ff.flac")
    heard = [(round(n.onset_s, 3), n.pitch) for n in transcribe(audio).notes]
    assert [p for t, p in heard if t < 1.9] == [70, 68], heard
    assert [abs(t - ref) <= 0.05 for (t, _), ref in zip(heard, (0.5, 1.0, 2.0))] == [True] * 3, heard


def test_a_koto_note_whose_second_partial_is_stronger_is_heard_at_its_fundamental():
    """A development render's koto (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``): a 75
    and an 80 whose 2nd partials are stronger than their fundamentals are heard at their own pitch
    (before session 13: as 87, their 2nd partial, and as 68, the subharmonic); the 70 and 83 around
    them keep theirs. The pp 82 under the 75's ring is not heard (by either hearing)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "koto_high_notes_2nd_partial.flac")
    heard = [(round(n.onset_s, 3), n.pitch) for n in transcribe(audio).notes if n.onset_s > 0.1]
    assert [p for _, p in heard] == [70, 75, 80, 83], heard
    assert [abs(t - ref) <= 0.05 for (t, _), ref in zip(heard, (0.249, 0.437, 1.187, 1.374))] == [True] * 4, heard


def test_a_koto_note_whose_fundamental_a_ringing_neighbour_masks_is_not_heard_at_its_partials():
    """A development render's koto (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``): an
    F4 (65, v34) plucked while an ff E4 (64) rings, then the E4 again (v54). At each attack the
    spectrum that rose shows only the new note's 3rd and 5th partials, which salience names as two
    pitches; they are partials of one pitch, and the note is heard at it (session 16,
    ``chord_common_fundamental``; before, as a "chord" reduced to its top voice: 93 and 92, each
    a miss and an extra). Every note is heard on time and nothing extra is heard, either way
    but those two."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" /
                       "koto_fundamental_masked_by_neighbour.flac")
    truth = [65, 64, 65, 64, 59]  # at 0 (the cut), 0.162, 0.537, 0.724, 1.099 s

    def heard(settings: HearingSettings) -> list[tuple[float, int]]:
        return [(round(n.onset_s, 3), n.pitch) for n in transcribe(audio, settings).notes]

    now = heard(HearingSettings())
    assert [p for _, p in now] == truth, now
    assert [abs(t - ref) <= 0.05 for (t, _), ref in zip(now, (0.0, 0.162, 0.537, 0.724, 1.099))] == [True] * 5, now
    before = heard(HearingSettings(chord_common_fundamental=False))
    assert [p for _, p in before] == [65, 64, 93, 92, 59], before


def test_a_pp_violin_note_right_after_an_ff_one_is_heard():
    """A development render's violin (the first 3.25 s, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    an ff A4 (69, v120) at 1.59 s, then a pp E4 (64, v16) at 2.68 s, bowed as the A4's release
    decays. The mixture's level keeps falling and pYIN keeps hearing the A4, so the E4 had no
    onset (before session 14 it was not heard). Its weak flux peak, where its own fundamental
    rises more than 20 dB, is now a note: heard on time (50 ms), at its pitch, softer than every
    other note, and nothing else changes."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "violin_pp_after_ff.flac")
    heard = transcribe(audio).notes
    assert [n.pitch for n in heard] == [66, 69, 64, 67], heard
    assert [abs(n.onset_s - t) <= 0.05 for n, t in zip(heard, (0.501, 1.592, 2.683, 2.955))] == [True] * 4, heard
    assert heard[2].velocity < min(n.velocity for i, n in enumerate(heard) if i != 2), heard


def test_cached_partial_bins_equal_a_fresh_computation_and_cannot_be_corrupted():
    """chord_pitches' cached partial bins are the bins of each partial's quarter-tone band, and a
    caller that writes into them cannot change what the next attack is heard with."""
    import librosa

    from musician.hearing import partial_bins, quarter_tone_band

    freqs = librosa.fft_frequencies(sr=44100, n_fft=4096)
    bins = partial_bins(freqs, 60, 62)
    for q in (60, 61, 62):
        f0 = midi_to_hz(q)
        fresh = [np.nonzero(quarter_tone_band(freqs, k * f0))[0] for k in range(1, 7)]
        assert all(np.array_equal(a, b) for a, b in zip(bins[q], fresh))
    with pytest.raises(ValueError):
        bins[60][0][0] = 0
    bins.clear()
    assert len(partial_bins(freqs, 60, 62)) == 3


def test_a_pp_piano_note_struck_while_a_louder_one_rings_is_heard():
    """A development render's piano (the first 1.55 s, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    a pp C5 (72, v16) at 1.249 s, struck while the F#5 before it (78, v55) still rings. The level
    does not rise and the flux peak is weak; the C5's fundamental rises 10 dB only over 50-90 ms
    (the 186 ms window takes that long to take in the attack), so before session 15 it was not
    heard. It is now: on time (50 ms), at its pitch, softer than every other note, the others
    unchanged."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "piano_pp_struck_under_ringing.flac")
    heard = transcribe(audio).notes
    assert [n.pitch for n in heard] == [72, 76, 78, 72], heard
    assert [abs(n.onset_s - t) <= 0.05 for n, t in zip(heard, (0.499, 0.687, 1.062, 1.249))] == [True] * 4, heard
    assert heard[3].velocity < min(n.velocity for n in heard[:3]), heard


def test_the_slower_weak_onset_rise_can_be_turned_off():
    """``weak_onset_steady_db = 0`` with session 17's legato options off is session 14's hearing:
    the pp C5 under the ringing F#5 is not heard. (With the weak-onset rule alone off, the legato
    rise of session 17 hears that C5 as its subharmonic, a 60 at 1.196 s: pYIN's pitch there is
    60, and the 60's own partials, the C5 among them, rose. The default hears the C5.)"""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "piano_pp_struck_under_ringing.flac")
    heard = transcribe(audio, HearingSettings(weak_onset_steady_db=0.0, legato_own_rise=False,
                                              legato_own_begin=False)).notes
    assert [n.pitch for n in heard] == [72, 76, 78], heard


def test_a_soft_legato_violin_note_a_fourth_above_a_louder_one_fading_is_heard_with_legato_own_rise():
    """A development render's violin (the first 4.85 s, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    a C5 (72, v56) bowed at 4.046 s, then, without a new attack, a pp F5 (77, v24) at 4.319 s.
    pYIN hears the step to 77; the three partials of 77 the hearing checked for a rise include
    2093 Hz, the C5's 4th partial, which falls with the louder C5, so the F5 is taken for an older
    note heard again and dropped (so it is with ``legato_own_rise`` off, as before session 17).
    With ``legato_own_rise`` (and ``legato_own_begin``; the defaults since session 17) its own
    partials (those the C5 does not share) show the rise, and it is heard on time, at its pitch;
    every other note is heard as before."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "violin_soft_fourth_legato.flac")
    onsets = (0.501, 1.046, 1.592, 2.683, 3.228, 3.501, 4.046, 4.319, 4.592)

    def heard(settings: HearingSettings) -> list[tuple[float, int]]:
        return [(n.onset_s, n.pitch) for n in transcribe(audio, settings).notes]

    now = heard(HearingSettings())
    assert [p for _, p in now] == [67, 62, 65, 72, 76, 77, 72, 77, 79], now
    assert [abs(t - ref) <= 0.05 for (t, _), ref in zip(now, onsets)] == [True] * 9, now
    before = heard(HearingSettings(legato_own_rise=False, legato_own_begin=False))
    assert [p for _, p in before] == [67, 62, 65, 72, 76, 77, 72, 79], before


def test_legato_rise_is_measured_on_the_new_notes_own_partials():
    """A synthetic spectrogram: a C5 (523 Hz, harmonics 1-6) fading 1 dB a frame, and an F5
    (698 Hz) whose own partials rise 12 dB over the same frames, its 3rd (2093 Hz) hidden under
    the C5's 4th. On all three of the F5's first partials the level falls (the fading note's
    share dominates); on its own partials it rises, by the 12 dB that was put there."""
    from musician.hearing import legato_rise_level
    freqs = np.linspace(0.0, 11025.0, 2049)
    frames = 20
    S = np.full((len(freqs), frames), 1e-6)
    t = np.arange(frames)

    def put(hz: float, db: np.ndarray) -> None:
        S[int(np.argmin(np.abs(freqs - hz)))] += 10.0 ** (db / 20.0)

    for k in range(1, 7):
        put(k * midi_to_hz(72), 40.0 - 3.0 * k - 1.0 * t)
    for k in range(1, 7):
        if k != 3:
            put(k * midi_to_hz(77), 0.0 - 3.0 * k + 12.0 * t / (frames - 1))
    spectrum = (S, freqs)
    on = legato_rise_level(spectrum, 77.0, 77.0, 72.0, HearingSettings())
    off = legato_rise_level(spectrum, 77.0, 77.0, 72.0, HearingSettings(legato_own_rise=False))
    assert on[-1] - on[0] == pytest.approx(12.0, abs=0.5), on
    assert off[-1] < off[0], off


def test_a_struck_marimba_note_heard_sharp_as_it_decays_is_not_a_legato_note_above_it():
    """A development render's marimba (the first 5.0 s, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    a D#4 (63, v59) struck at 4.319 s and an E4 (64) struck at 4.864 s. As the 63 decays, pYIN hears
    it sharp (63.5-63.8), a "pitch change" to 64 without an attack, and the 64's own partials (its
    band holds the 63's skirt, 25 dB under the 63) ripple up 10 dB: the own-partials rise alone
    lets an extra 64 through at 4.49 s. The check ``legato_own_below_db`` (on) throws it away: the
    new semitone's own partials lie far below the old note's own, so they are its leak."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "marimba_struck_note_heard_sharp.flac")
    onsets = (0.501, 1.592, 1.864, 2.410, 3.501, 4.046, 4.319, 4.864)

    def heard(settings: HearingSettings) -> list[tuple[float, int]]:
        return [(n.onset_s, n.pitch) for n in transcribe(audio, settings).notes]

    now = heard(HearingSettings())
    assert [p for _, p in now] == [68, 73, 71, 70, 68, 66, 63, 64], now
    assert [abs(t - ref) <= 0.05 for (t, _), ref in zip(now, onsets)] == [True] * 8, now
    without_check = heard(HearingSettings(legato_own_below_db=float("inf")))
    assert [p for _, p in without_check] == [68, 73, 71, 70, 68, 66, 63, 64, 64], without_check


def test_a_legato_change_far_below_the_old_notes_own_partials_is_its_leak():
    """A synthetic spectrogram: a note at MIDI 63 (harmonics 1-6) decaying 1 dB a frame, its skirt
    in the next semitone's bands 25 dB under it, rippling +-5 dB. Heard as a change to 64 at frame
    10, it is the 63's leak (25 dB below, more than ``legato_own_below_db`` = 15); a 64 of its own,
    6 dB under the 63, is not. A change to the octave below is never called a leak: every partial
    of the 63 is one of the 51's, so the 63 has none of its own to compare with."""
    from musician.hearing import is_harmonic_of, legato_leak_of_old_note
    freqs = np.linspace(0.0, 11025.0, 2049)
    frames = 20
    t = np.arange(frames)

    def spectrum_with(below_db: float, ripple_db: float) -> tuple[np.ndarray, np.ndarray]:
        S = np.full((len(freqs), frames), 1e-6)
        for k in range(1, 7):
            old = 40.0 - 3.0 * k - 1.0 * t
            S[int(np.argmin(np.abs(freqs - k * midi_to_hz(63))))] += 10.0 ** (old / 20.0)
            new = old - below_db + ripple_db * np.sin(t)
            S[int(np.argmin(np.abs(freqs - k * midi_to_hz(64))))] += 10.0 ** (new / 20.0)
        return S, freqs

    s = HearingSettings()
    assert legato_leak_of_old_note(spectrum_with(25.0, 5.0), 63.6, 63.0, 10, 9, s)
    assert not legato_leak_of_old_note(spectrum_with(6.0, 0.0), 64.0, 63.0, 10, 9, s)
    assert not legato_leak_of_old_note(spectrum_with(25.0, 5.0), 51.0, 63.0, 10, 9, s)
    assert is_harmonic_of(63.0, 51.0) and is_harmonic_of(82.0, 63.0) and not is_harmonic_of(64.0, 63.0)


def test_a_soft_legato_note_a_semitone_above_a_louder_one_starts_when_the_louder_gives_way():
    """A development render's violin (the first 3.5 s, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    a C#6 (85, v99) bowed at 1.437 s and a soft D6 (86, v35) that follows it without an attack at
    1.812 s. The D6's band holds the louder C#6's skirt, so the D6's own partials were last 20 dB
    below their settled level long before the C#6 gives way: without ``legato_after_old_peak``
    the D6 is placed at 1.66 s (152 ms early, a miss); with it (the default) it starts no earlier
    than the C#6's own partials peak, within 50 ms of the truth. (The pp C#6 at 2.749 s is missed
    either way.)"""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts" / "violin_soft_semitone_after_loud.flac")
    d6 = 1.812

    def heard(settings: HearingSettings) -> list[tuple[float, int]]:
        return [(n.onset_s, n.pitch) for n in transcribe(audio, settings).notes]

    now = heard(HearingSettings())
    assert [p for _, p in now] == [78, 76, 81, 85, 86, 88, 86, 86], now
    assert abs(now[4][0] - d6) <= 0.05, now
    before = heard(HearingSettings(legato_after_old_peak=False))
    assert [p for _, p in before] == [78, 76, 81, 85, 86, 88, 86, 86], before
    assert before[4][0] < d6 - 0.10, before


def test_a_legato_start_waits_for_the_louder_semitone_neighbour_only():
    """A synthetic spectrogram: an old note at MIDI 73 whose own partials swell to a peak at frame
    8 and then fade, and a new note at 74 whose own partials rise from frame 10. The start search
    from frame 0 begins at the old note's peak when the old note is the louder and the new one
    is still quiet there; not when the old note is the softer, nor when the new note already
    sounds at that peak, nor when the step is larger than a semitone."""
    from musician.hearing import after_old_notes_peak, own_partials_db
    freqs = np.linspace(0.0, 11025.0, 4097)
    frames = 20
    t = np.arange(frames)

    def spectrum_with(old_db: float, new_from: int, old: float = 73.0) -> tuple[np.ndarray, np.ndarray]:
        S = np.full((len(freqs), frames), 1e-6)
        for k in range(1, 4):
            level = old_db - 3.0 * k - 2.0 * np.abs(t - 8)
            S[int(np.argmin(np.abs(freqs - k * midi_to_hz(old))))] += 10.0 ** (level / 20.0)
            new = np.where(t >= new_from, 20.0 - 3.0 * k, -40.0)
            S[int(np.argmin(np.abs(freqs - k * midi_to_hz(74))))] += 10.0 ** (new / 20.0)
        return S, freqs

    s = HearingSettings()

    def start(spectrum: tuple[np.ndarray, np.ndarray], old: float = 73.0) -> int:
        own = own_partials_db(spectrum, 74.0, old)
        settled = float(own[12:18].max())
        return after_old_notes_peak(spectrum, 74.0, old, own, settled, 0, 12, s)

    assert start(spectrum_with(40.0, 10)) == 8  # louder old note, new one quiet at its peak
    assert start(spectrum_with(0.0, 10)) == 0  # the old note is the softer
    assert start(spectrum_with(40.0, 5)) == 0  # the new note already sounds at the old one's peak
    assert start(spectrum_with(40.0, 10, old=72.0), old=72.0) == 0  # a whole tone: no bound


def test_a_soft_repluck_of_a_ringing_koto_string_is_a_new_note():
    """0-2.3 s excerpt of dev render koto_60bpm_x143 (6.3-8.6 s; fixtures/hearing_excerpts/
    PROVENANCE.md): a C6 (84) plucked ff at 0.7 s, re-plucked pp at 1.2 s and mp at 1.7 s. At the
    pp re-pluck the old sound, decayed 14 dB, stops and the new one sounds under it: no level
    rise, no new partial. With ``stopped_repluck`` (the default) it is heard within 50 ms; without
    it, it is dropped as a flux peak in noise (three C6 become two)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts"
                       / "koto_soft_repluck_of_ringing_string.flac")

    def c6s(settings: HearingSettings) -> list[float]:
        return [n.onset_s for n in transcribe(audio, settings).notes if n.pitch == 84]

    now = c6s(HearingSettings())
    assert len(now) == 3 and all(abs(t - truth) <= 0.05 for t, truth in zip(now, (0.7, 1.2, 1.7))), now
    before = c6s(HearingSettings(stopped_repluck=False))
    assert len(before) == 2 and not any(abs(t - 1.2) <= 0.05 for t in before), before


def test_a_stopped_and_replucked_string_needs_a_decayed_falling_sound_that_stops():
    """Per-frame levels: a pluck at frame 0 (peak -10 dBFS) decaying 0.5 dB a frame; at frame 40
    (an onset) the level falls 8 dB within the attack window. That is a string stopped and
    plucked again more softly; not so for a held note (no decay before), nor where the level
    holds after the onset (a new sound as loud as the old), nor within the last note's own
    attack."""
    from musician.hearing import stopped_and_plucked_again
    s = HearingSettings()
    attack = 13
    decaying = -10.0 - 0.5 * np.arange(80)
    stopped = decaying.copy()
    stopped[40:] = decaying[40] - np.minimum(np.arange(40), 4) * 2.0  # falls 8 dB, then holds
    assert stopped_and_plucked_again(stopped, 40, 0, attack, s)
    holding = decaying.copy()
    holding[40:] = decaying[40]
    assert not stopped_and_plucked_again(holding, 40, 0, attack, s)  # a new sound as loud
    held = np.full(80, -10.0)
    held[40:] = -10.0 - np.minimum(np.arange(40), 4) * 2.0
    assert not stopped_and_plucked_again(held, 40, 0, attack, s)  # a held note that stops
    assert not stopped_and_plucked_again(stopped, 40, 30, attack, s)  # within the last attack


def test_a_partial_of_a_ringing_note_named_as_a_note_is_dropped_only_where_it_did_not_rise():
    """A spectrogram (frames of 11.6 ms) with A4 (440 Hz) ringing from frame 0, decaying, and a
    note heard 0.5 s later an octave up (A5, 880 Hz = A4's 2nd partial). Where nothing new
    sounds at 880 Hz (the ringing note's partial only), ``partial_echo_rise_db`` drops it; where
    a new A5 is plucked there (880 Hz rises 20 dB) it stays; a note at an unrelated pitch (C6)
    and everything with the option off (the default) stay."""
    from musician.hearing import without_partial_echoes
    frame_s = 256 / 22050
    freqs = np.fft.rfftfreq(4096, 1 / 22050)
    n = 200
    decay = 10 ** (-0.01 * np.arange(n))  # 0.2 dB a frame
    S = np.zeros((len(freqs), n))
    for k in (1, 2, 3):
        S[np.argmin(np.abs(freqs - 440.0 * k))] = decay / k
    c = int(round(0.5 / frame_s))
    S[np.argmin(np.abs(freqs - 1046.5))] = np.where(np.arange(n) >= c + 1, 0.5, 0.005)
    plucked = S.copy()
    plucked[np.argmin(np.abs(freqs - 880.0))] += np.where(np.arange(n) >= c + 1, 5.0, 0.0)
    ringing = [NoteEvent(0.0, 69, 80, 0.4), NoteEvent(c * frame_s, 81, 40, 0.3)]
    unrelated = [NoteEvent(0.0, 69, 80, 0.4), NoteEvent(c * frame_s, 84, 40, 0.3)]
    on = HearingSettings(partial_echo_rise_db=10.0, partial_echo_s=1.5)
    assert [x.pitch for x in without_partial_echoes(ringing, (S, freqs), frame_s, on)] == [69]
    assert [x.pitch for x in without_partial_echoes(ringing, (plucked, freqs), frame_s, on)] == [69, 81]
    assert [x.pitch for x in without_partial_echoes(unrelated, (S, freqs), frame_s, on)] == [69, 84]
    assert HearingSettings().partial_echo_rise_db <= 0  # off by default (not kept on dev, session 18)


def test_a_bowed_note_whose_second_partial_is_strongest_keeps_its_pitch_with_the_odd_partial_check():
    """A development render's violin (excerpt, see ``fixtures/hearing_excerpts/PROVENANCE.md``):
    G3 bowed again at 0.46 s and A3 at 1.21 s, each with a 2nd partial far above its fundamental.
    With ``salience_own_partials_db`` (off by default: not kept on the development renders,
    session 19) the octave-up rename of ``relative_with_most_salience`` is refused where the
    note's odd partials rose within 15 dB of its even ones: both are heard at their own pitch,
    not an octave up (G4, A4)."""
    audio = read_audio(Path(__file__).parent / "fixtures" / "hearing_excerpts"
                       / "violin_g3_strong_second_partial.flac")
    heard = transcribe(audio, HearingSettings(salience_own_partials_db=15.0))
    pitches = [n.pitch for n in heard]
    assert 67 not in pitches and 69 not in pitches, [(round(n.onset_s, 3), n.pitch) for n in heard]
    assert any(n.pitch == 57 and abs(n.onset_s - 1.212) <= 0.05 for n in heard)
    assert any(n.pitch == 55 and 0.4 <= n.onset_s <= 0.6 for n in heard)
    assert HearingSettings().salience_own_partials_db <= 0  # off by default (session 19's rule)


def test_own_partials_heard_db_compares_the_partials_a_relative_does_not_share():
    """Partials 1-8 of a pitch: against its octave (ratio 2) the odd ones are its own."""
    from musician.hearing import own_partials_heard_db
    valid = np.ones(8, bool)
    only_even = np.array([0.0, 1.0, 0.0, 0.5, 0.0, 0.3, 0.0, 0.2])
    with_odd = np.array([0.1, 1.0, 0.3, 0.5, 0.0, 0.3, 0.0, 0.2])
    assert own_partials_heard_db(only_even, valid, 2) == float("-inf")
    assert own_partials_heard_db(with_odd, valid, 2) == pytest.approx(20 * np.log10(0.3))
    assert own_partials_heard_db(np.zeros(8), valid, 2) == float("inf")


def test_newest_pitch_keeps_a_slow_attack_begun_before_the_flux_peak_with_newest_swell_db():
    """A spectrogram (11.6 ms frames): G#4 (415 Hz) swelling 60 dB over the 0.2 s before a flux
    peak at frame 50, flat across it, and its octave (831 Hz) rising 34 dB at the peak. By
    default ``newest_pitch`` names the octave (the one that rose across the peak); with
    ``newest_swell_db`` (off by default: not kept on the development renders, session 19) the
    swell keeps G#4."""
    from musician.hearing import newest_pitch
    freqs = np.fft.rfftfreq(4096, 1 / 22050)
    n = 100
    S = np.zeros((len(freqs), n))
    frames = np.arange(n)
    S[np.argmin(np.abs(freqs - midi_to_hz(68)))] = np.where(
        frames < 35, 0.001, np.minimum(1.0, 0.001 * 10 ** ((frames - 35) * 0.25)))
    S[np.argmin(np.abs(freqs - midi_to_hz(80)))] = np.where(frames > 50, 0.5, 0.01)
    pitches = np.full(10, 68.0)
    assert newest_pitch((S, freqs), pitches, 50, 51, HearingSettings()) == 80
    assert newest_pitch((S, freqs), pitches, 50, 51, HearingSettings(newest_swell_db=20.0)) == 68
    assert HearingSettings().newest_swell_db <= 0  # off by default (session 19's rule)
