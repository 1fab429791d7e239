"""piano_hand: a noisy recording is placed on the babbling's level scale by the notes that stand
clear of its noise floor (config ``placement_snr_db``, ``learner.clear_of_noise``,
``percepts.attack_snr_db``). Broadband noise fills a soft note's high octaves, its brightness
then predicts it too soft, and through the median the whole recording was placed too soft."""

from __future__ import annotations

import numpy as np

from musician_piano_hand.learner import PLACEMENT_MIN_NOTES, TimbreLevel, clear_of_noise
from musician_piano_hand.percepts import Spectra, attack_snr_db

FRAME_S = 0.01


def _spectra(peaks: list[float], onsets_s: list[float], floor: float, rng, seconds: float = 8.0):
    """Six octave bands of a recording: white-ish noise at ``floor`` per band plus a note at each
    onset (``peaks``: its attack's power per band), decaying with a 0.3 s time constant."""
    times = np.arange(0.0, seconds, FRAME_S)
    octaves = floor * rng.uniform(0.8, 1.2, (6, len(times)))
    for t0, p in zip(onsets_s, peaks):
        after = times >= t0
        octaves[:, after] += p * np.exp(-(times[after] - t0) / 0.3)
    zeros = np.zeros(len(times))
    return Spectra(zeros, times, zeros, np.asarray(onsets_s), np.zeros((1, len(times))), times,
                   octaves)


def test_an_attack_stands_above_the_noise_floor_by_its_power_whatever_the_gain():
    rng = np.random.default_rng(0)
    onsets = [1.0, 3.0, 5.0]
    sp = _spectra([1e-3, 1e-1, 10.0], onsets, 1e-4, rng)
    snr = attack_snr_db(sp, sp.onsets_s)
    assert snr[0] < snr[1] < snr[2]
    assert np.allclose(np.diff(snr), 20.0, atol=1.0)  # 20 dB more power, 20 dB higher
    louder = Spectra(sp.energy, sp.energy_times_s, sp.novelty, sp.onsets_s, sp.bands_db,
                     sp.band_times_s, sp.octaves * 1000.0)
    assert np.allclose(attack_snr_db(louder, louder.onsets_s), snr)


def test_an_attack_masked_by_what_still_rings_is_not_taken_for_noise():
    """A faint note 50 ms after a loud one adds less than the loud one's ringing loses: its
    attack adds no power, which says nothing about noise (``-inf``, kept by the placement)."""
    rng = np.random.default_rng(1)
    sp = _spectra([10.0, 1e-3], [1.0, 1.05], 1e-6, rng)
    snr = attack_snr_db(sp, sp.onsets_s)
    assert np.isfinite(snr[0]) and np.isneginf(snr[1])
    assert clear_of_noise(snr, 30.0) is None  # the loud note is clear: nothing left out


def test_a_noisy_recording_is_placed_by_its_clear_notes_as_the_clean_one_is():
    """24 notes whose level follows their brightness exactly (the clean recording's offsets are
    all 0 dB). Noise makes the softest half look duller: their predicted level falls by 4 dB, so
    their offsets rise, and the median of all notes places the recording 2 dB off. Placed by the
    notes 30 dB or more above the noise floor it sits where the clean recording does."""
    n = 24
    weights = [0.0, 0.0, 0.0, 0.0, 2.0, 0.0]
    timbre = TimbreLevel(weights, 80.0, 0.0, False)
    bright = np.full((n, 6), -40.0)
    bright[:, 4] = np.linspace(-50.0, -30.0, n)
    level = bright @ np.asarray(weights) + 80.0  # peak level of each note, dB
    new_db = np.full((n, 1, 3), -200.0)
    new_db[:, 0, 1] = level  # percept_energy_db's peak is this frame's level
    snr = np.linspace(10.0, 50.0, n)  # the softest notes nearest the floor
    noisy = bright.copy()
    noisy[: n // 2 + 1, 4] -= 2.0  # 4 dB lower predicted level for the soft half (and the middle note)
    clean_ref = timbre.reference_for(new_db, bright)
    assert abs(timbre.reference_for(new_db, noisy) - clean_ref) > 1.0
    clear = clear_of_noise(snr, 30.0)
    assert clear is not None and clear.sum() == np.sum(snr >= 30.0) >= PLACEMENT_MIN_NOTES
    assert np.isclose(timbre.reference_for(new_db, noisy, clear), clean_ref, atol=1e-9)


def test_a_clean_recording_or_too_few_clear_notes_change_nothing():
    assert clear_of_noise(np.full(20, 60.0), 30.0) is None  # every note clear
    assert clear_of_noise(np.linspace(10.0, 50.0, 20), 0.0) is None  # switched off
    few = np.r_[np.full(20, 10.0), np.full(PLACEMENT_MIN_NOTES - 1, 40.0)]
    assert clear_of_noise(few, 30.0) is None  # too few to place by: all notes
    enough = np.r_[np.full(20, 10.0), np.full(PLACEMENT_MIN_NOTES, 40.0)]
    assert clear_of_noise(enough, 30.0).sum() == PLACEMENT_MIN_NOTES


def test_weak_onsets_do_not_place_the_recording() -> None:
    """The notes only the weak-onset rule found (soft notes under ringing) are left out of the
    placement; the clearly struck notes place it, the noise check applied to them alone."""
    from musician_piano_hand.learner import PLACEMENT_MIN_NOTES, placing_notes

    n = 2 * PLACEMENT_MIN_NOTES
    weak = np.zeros(n, bool)
    weak[:3] = True
    assert placing_notes(None, None, 30.0) is None
    assert placing_notes(np.zeros(n, bool), None, 30.0) is None
    assert placing_notes(weak, None, 30.0).tolist() == (~weak).tolist()
    snr = np.full(n, 50.0)
    snr[:3] = 5.0  # the weak notes are also under the noise margin: the strong ones are all clear
    assert placing_notes(weak, snr, 30.0).tolist() == (~weak).tolist()
    snr[5] = 10.0  # one strong note in the noise: left out too
    expect = ~weak
    expect[5] = False
    assert placing_notes(weak, snr, 30.0).tolist() == expect.tolist()
    # the median placement no longer moves with how many soft notes were found
    from musician_piano_hand.learner import TimbreLevel

    timbre = TimbreLevel([0.0] * 6, 0.0, 0.0, False)
    levels = np.r_[np.full(3, -40.0), np.linspace(-10.0, -1.0, n - 3)]
    new_db = np.full((n, 1, 4), -80.0)
    new_db[:, 0, 1] = levels
    bright = np.zeros((n, 6))
    placed = timbre.reference_for(new_db, bright, placing_notes(weak, None, 30.0))
    assert placed == timbre.reference_for(new_db[3:], bright[3:])
    assert placed > timbre.reference_for(new_db, bright) + 0.5
