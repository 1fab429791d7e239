"""musician.hearing on real sampled instruments: the FluidR3 melody fixtures (see their
PROVENANCE.md), the Steinway melodies of piano_hand, and the command ``musician transcribe``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from musician.audio_io import read_audio, read_score
from musician.hearing import transcribe, velocity_from_db
from musician.matching import transcription_f1 as note_f1
from musician.types import Audio, NoteEvent, Score

FIXTURES = Path(__file__).parent / "fixtures" / "hearing"
INDEX = json.loads((FIXTURES / "index.json").read_text())
TEST_STEMS = [k for k, v in INDEX.items() if v["split"] == "test"]
INSTRUMENTS = sorted({v["instrument"] for v in INDEX.values()})
F1_BELOW_TARGET = {
    "koto": "pooled F1 0.818 < 0.95 (koto_110bpm_t305 0.818, koto_160bpm_t305 0.818)",
}
"""Instruments whose test-split F1 is below 0.95, with the figures measured when the fresh test
split (seed 305, session 15, branch s15hear) was scored once, with the hearing frozen at 89ed599
and with main's at 4c9cf7a (identical on every file): piano 0.979, marimba 0.979, xylophone
0.957, violin 0.979, flute 0.960 reach it (5 of 6); koto does not. Pooled with the retired
seed-304 split (48 notes per instrument, the same with either hearing): piano 0.925, marimba
0.989, xylophone 0.968, violin 0.925, flute 0.958, koto 0.913 (3 of 6).
The retired splits (files removed, entries ``retired`` in index.json): seed 304, scored once in
session 14 with the hearing frozen at 2f048e1 and main's at 2ead7be (piano 0.870, marimba 1.000,
xylophone 0.979, violin 0.870 (main 0.844), flute 0.957, koto 1.000), looked at a second time in
session 15 with 89ed599 (the same); seed 303, scored once in
session 13 with the hearing frozen at f6d797e and main's at 2caf7fc (piano 0.979, marimba 1.000,
xylophone 1.000, violin 0.864, flute 0.957, koto 0.979), looked at a second time in session 14
with 2f048e1 (violin 0.889, flute 0.979, the rest the same); seed 302, scored once in
session 12 with the hearing frozen at ae26dd9 and main's at 6848c18 (piano 1.000, marimba 1.000,
xylophone 0.979, violin 0.979, koto 0.958, flute 0.894; looked at a second time in session 13
with f6d797e: koto 1.000, the rest the same), seed 301, scored once in session 11 with main's
hearing at 4e7016f (piano 0.979, marimba 1.000, xylophone 0.958, violin 0.870, flute 0.917, koto
0.864), and seed 13, scored deliberately three times in sessions 10-11 (its last figures: flute
0.936, violin 0.889, koto 0.958, piano 0.957, marimba and xylophone 1.000; its history is in the
README and in the git log of this file)."""


@pytest.fixture(scope="module")
def heard() -> dict[str, tuple[Score, Score]]:
    """Truth and transcription of every test-split fixture (transcribed once)."""
    return {stem: (read_score(FIXTURES / f"{stem}.mid"), transcribe(read_audio(FIXTURES / f"{stem}.flac")))
            for stem in TEST_STEMS}


def matched(truth: Score, estimate: Score) -> list[tuple[NoteEvent, NoteEvent]]:
    """Pairs of true and heard notes at one pitch with onsets within 50 ms."""
    pairs = []
    for ref in truth:
        close = [h for h in estimate if h.pitch == ref.pitch and abs(h.onset_s - ref.onset_s) <= 0.05]
        if close:
            pairs.append((ref, close[0]))
    return pairs


@pytest.mark.parametrize("instrument", [
    pytest.param(name, marks=pytest.mark.xfail(reason=f"{name}: {F1_BELOW_TARGET[name]}", strict=True))
    if name in F1_BELOW_TARGET else name for name in INSTRUMENTS])
def test_note_f1_on_each_instrument(heard, instrument):
    stems = [s for s in TEST_STEMS if INDEX[s]["instrument"] == instrument]
    assert len(stems) >= 2
    f1 = note_f1(joined([heard[s][0] for s in stems]), joined([heard[s][1] for s in stems]))
    per_melody = {s: round(note_f1(*heard[s]), 3) for s in stems}
    assert f1 >= 0.95, f"{instrument}: note F1 {f1:.3f} over its test melodies {per_melody}"


def joined(scores: list[Score], gap_s: float = 100.0) -> Score:
    """Melodies one after another, ``gap_s`` apart: one F1 over all their notes."""
    return Score(tuple(NoteEvent(n.onset_s + k * gap_s, n.pitch, n.velocity, n.duration_s)
                       for k, score in enumerate(scores) for n in score))


SPEARMAN_BELOW_TARGET: set[str] = set()
"""Instruments whose loudness/velocity Spearman is still below 0.8 (reported in the note)."""


@pytest.mark.parametrize("instrument", [
    pytest.param(name, marks=pytest.mark.xfail(reason="Spearman below the 0.8 target",
                                               strict=True))
    if name in SPEARMAN_BELOW_TARGET else name for name in INSTRUMENTS])
def test_heard_loudness_ranks_like_velocity(heard, instrument):
    from scipy.stats import spearmanr

    pairs = [p for s in TEST_STEMS if INDEX[s]["instrument"] == instrument for p in matched(*heard[s])]
    assert len(pairs) >= 12
    rho = spearmanr([r.velocity for r, _ in pairs], [h.loudness_db for _, h in pairs]).statistic
    assert rho >= 0.8, f"{instrument}: Spearman {rho:.3f} over {len(pairs)} notes"
    velocity_rho = spearmanr([r.velocity for r, _ in pairs], [h.velocity for _, h in pairs]).statistic
    assert velocity_rho == pytest.approx(rho, abs=0.05)  # velocities keep the loudness order


def test_five_instruments_and_every_tempo_and_dynamic_are_covered():
    assert len(INSTRUMENTS) >= 5
    assert {INDEX[s]["instrument"] for s in TEST_STEMS} == set(INSTRUMENTS)
    assert {v["tempo_bpm"] for v in INDEX.values()} >= {60, 160}
    velocities = [n.velocity for s in TEST_STEMS for n in read_score(FIXTURES / f"{s}.mid")]
    assert min(velocities) <= 24 and max(velocities) >= 116  # pp and ff
    total = sum(p.stat().st_size for p in FIXTURES.iterdir())
    assert total < 5e6


def test_the_test_split_is_fresh_and_the_retired_one_is_gone():
    """The test split's seed is no development or retired seed, and the retired split (scored
    three times) left only its index entries: nothing can score it by accident."""
    test_seeds = {INDEX[s]["seed"] for s in TEST_STEMS}
    other_seeds = {v["seed"] for v in INDEX.values() if v["split"] != "test"}
    assert test_seeds and not test_seeds & other_seeds
    retired = [k for k, v in INDEX.items() if v["split"] == "retired"]
    assert retired and not any((FIXTURES / f"{k}{x}").exists() for k in retired for x in (".flac", ".mid"))
    assert all((FIXTURES / f"{k}{x}").exists() for k in INDEX if k not in retired for x in (".flac", ".mid"))


def test_every_note_has_pitch_loudness_velocity_and_duration(heard):
    truth, estimate = heard[TEST_STEMS[0]]
    assert len(estimate) > 0
    for n in estimate:
        assert isinstance(n.pitch, int) and 1 <= n.velocity <= 127
        assert n.loudness_db is not None and n.loudness_db < 0 and n.duration_s > 0


STEINWAY = Path(__file__).parents[1] / "plugins" / "piano_hand" / "musician_piano_hand" / "data"
STEINWAY_BELOW_TARGET = {"m3"}
"""Steinway melodies whose F1 is still below 0.95 (measured: m3 0.923, as at the branch start of
session 6; the repeated C3 at 1.333 s and D3 at 2.667 s are missed: the recording has no rise at
either pitch there, only a broadband thump of +12-15 dB, which the stale gate refuses as a knock
over a string still ringing)."""


@pytest.mark.parametrize("melody", [
    pytest.param(m, marks=pytest.mark.xfail(reason="F1 below the 0.95 target (measured figures above)", strict=True))
    if m in STEINWAY_BELOW_TARGET else m for m in ("m1", "m2", "m3")])
def test_note_f1_on_the_steinway_melodies(melody):
    truth = read_score(STEINWAY / f"{melody}.mid")
    f1 = note_f1(truth, transcribe(read_audio(STEINWAY / f"{melody}.flac")))
    assert f1 >= 0.95, f"{melody}: note F1 {f1:.3f}"


@pytest.mark.xfail(reason="only 1 of 8 piano triads heard as a chord, top voice right in 1 "
                          "(session 13; 2 and 2 before the salience rename)", strict=True)
def test_chords_are_reduced_to_their_top_voice_with_a_warning(caplog):
    truth = read_score(FIXTURES / "piano_chords.mid")
    tops: dict[float, int] = {}
    for n in truth:
        tops[n.onset_s] = max(tops.get(n.onset_s, 0), n.pitch)
    top_voice = Score(tuple(NoteEvent(t, p, 64, 0.3) for t, p in tops.items()))
    with caplog.at_level("WARNING", logger="musician.hearing"):
        estimate = transcribe(read_audio(FIXTURES / "piano_chords.flac"))
    assert f"heard {len(tops)} chord(s)" in caplog.text
    assert note_f1(top_voice, estimate) >= 0.95


def test_velocity_follows_the_general_midi_curve():
    from musician.hearing import VELOCITY_127_DBFS

    assert velocity_from_db(VELOCITY_127_DBFS) == pytest.approx(127.0)
    assert velocity_from_db(VELOCITY_127_DBFS - 20.0) == pytest.approx(127.0 * 10 ** (-0.5))
    assert velocity_from_db(-200.0) == 1.0 and velocity_from_db(0.0) == 127.0


def test_silence_and_too_short_audio():
    from musician.errors import AudioInputError

    assert len(transcribe(Audio.silence(1.0))) == 0
    with pytest.raises(AudioInputError):
        transcribe(Audio.silence(0.01))


def test_transcribe_command_prints_notes_and_writes_midi(tmp_path):
    from click.testing import CliRunner

    from musician.cli import main

    # a development melody: this checks the command (table, MIDI, plot); the held-out split's
    # accuracy is test_note_f1_on_each_instrument's (session 14: the first stem of split 304,
    # piano_110bpm_t304, was heard at 0.870, below this test's 0.9)
    stem = next(k for k, v in INDEX.items() if v["split"] == "dev")
    midi, png = tmp_path / "heard.mid", tmp_path / "heard.png"
    result = CliRunner().invoke(main, ["transcribe", str(FIXTURES / f"{stem}.flac"), "-o", str(midi),
                                       "--plot", str(png)])
    assert result.exit_code == 0, result.output
    truth = read_score(FIXTURES / f"{stem}.mid")
    from musician.types import note_name

    assert note_name(truth[0].pitch) in result.output and "velocity" in result.output
    written = read_score(midi)
    assert note_f1(truth, written) >= 0.9
    at = 0  # the MIDI holds the notes the table printed, in order
    for note in written:
        at = result.output.find(note_name(note.pitch), at)
        assert at >= 0, (note_name(note.pitch), result.output)
        at += 1
    assert png.stat().st_size > 10_000


def test_transcribe_command_bad_input_is_one_line_exit_2(tmp_path):
    from click.testing import CliRunner

    from musician.cli import main

    bad = tmp_path / "noise.wav"
    bad.write_bytes(b"not audio")
    for path in (bad, tmp_path / "missing.wav"):
        result = CliRunner().invoke(main, ["transcribe", str(path)])
        assert result.exit_code == 2
        assert result.output.strip().startswith("error:") and len(result.output.strip().splitlines()) == 1
