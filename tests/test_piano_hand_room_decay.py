"""piano_hand: a recording is heard in a room when none of its silences dies away faster than a
0.8 s reverberation time allows (``percepts.silence_decays``, ``reverberant(rule="decay")``),
however densely it is played, and such a recording is placed with the room map by default
(``placement_room_pcr``; issue 14, session 19). Session 18's rule (the quiet tenth of the frames
against the loud ones) flagged a dense dry recording too, such as the C3-C5 development target."""

from __future__ import annotations

import numpy as np
import pytest

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.percepts import ROOM_DECAY_DB_S, Spectra, reverberant, silence_decays

FRAME_S = 0.005


def _melody(ioi_s: float, notes_per_phrase: int, room: bool = False, noise_db: float | None = None,
            phrases: int = 5, gap_s: float = 2.0) -> Spectra:
    """Octave-band power (6 x frames, falling 6 dB per band) of phrases of notes every ``ioi_s``
    held 90 % of it, each sustained at 0 dB falling 10 dB/s, then damped at 80 dB/s (a dry
    piano's damper), ``gap_s`` of silence between the phrases; ``room``: plus a 1 s room's tail
    (6 dB under the note, 60 dB/s after it ends); ``noise_db``: plus white noise (rising 3 dB
    per band)."""
    onsets, t = [], 1.0
    for _ in range(phrases):
        for _ in range(notes_per_phrase):
            onsets.append(t)
            t += ioi_s
        t += gap_s
    times = np.arange(0.0, t + 1.0, FRAME_S)
    power = np.zeros(len(times))
    held = 0.9 * ioi_s
    for onset in onsets:
        age = times - onset
        on = age >= 0
        sustain = -10.0 * np.minimum(age, held)
        db = sustain - 80.0 * np.maximum(age - held, 0.0)
        power += np.where(on, 10.0 ** (db / 10.0), 0.0)
        if room:
            wet = -6.0 + sustain - 60.0 * np.maximum(age - held, 0.0)
            power += np.where(on, 10.0 ** (wet / 10.0), 0.0)
    octaves = power[None, :] * 10.0 ** (-0.6 * np.arange(6))[:, None]
    if noise_db is not None:
        octaves = octaves + 10.0 ** ((noise_db + 3.0 * np.arange(6)[:, None] - 10.0) / 10.0)
    zeros = np.zeros(len(times))
    return Spectra(zeros, times, zeros, np.asarray(onsets), np.zeros((1, len(times))), times,
                   octaves)


def test_a_dense_dry_melody_is_not_heard_in_a_room_but_a_roomy_one_is():
    dense, roomy = _melody(0.3, 16, gap_s=1.0), _melody(0.3, 16, room=True, gap_s=1.0)
    assert reverberant(dense, "floor")  # session 18's rule: the quiet tenth lies inside the notes
    assert not reverberant(dense) and reverberant(roomy)
    assert silence_decays(dense).max() > ROOM_DECAY_DB_S > silence_decays(roomy).max()
    assert 60.0 <= silence_decays(roomy).max() < 72.0  # the 1 s room's 60 dB/s, the damper's 80


def test_sparse_dry_noisy_and_silence_free_recordings_are_not_heard_in_a_room():
    assert not reverberant(_melody(0.6, 4))
    assert not reverberant(_melody(0.3, 16, noise_db=-30.0, gap_s=1.0))  # hiss: too few silences measured
    legato = _melody(0.3, 60, phrases=1, gap_s=0.0)  # no silence but the end: not enough to tell
    assert len(silence_decays(legato)) < 3 and not reverberant(legato, "decay")
    empty = Spectra(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(0), np.zeros((1, 1)),
                    np.zeros(1), None)
    assert not reverberant(empty) and len(silence_decays(empty)) == 0
    with pytest.raises(ValueError):
        reverberant(_melody(0.6, 4), "echo")


def test_the_room_detector_is_configurable():
    assert PianoHandConfig().room_detector == "decay"
    from musician.errors import ConfigError
    with pytest.raises(ConfigError):
        PianoHandConfig(room_detector="echo")


def test_the_dense_dry_c3c5_development_target_is_not_heard_in_a_room():
    """Session 18's rule flagged ``dev_c3c5`` (the renders' usual short room, 0.4 s at -20 dB)
    and its intensity accuracy fell 0.958 -> 0.604; its silences die away at up to 94 dB/s."""
    from pathlib import Path

    import soundfile as sf

    from musician.types import Audio
    from musician_piano_hand.percepts import analyse

    path = (Path(__file__).resolve().parents[1] / "plugins" / "piano_hand" / "musician_piano_hand"
            / "data" / "heldout" / "dev_c3c5.flac")
    samples, rate = sf.read(path, dtype="float32")
    spectra = analyse(Audio(samples, rate), PianoHandConfig(keys="C3-C5"))
    assert reverberant(spectra, "floor")
    assert not reverberant(spectra)
    assert len(silence_decays(spectra)) >= 3 and silence_decays(spectra).max() > ROOM_DECAY_DB_S
