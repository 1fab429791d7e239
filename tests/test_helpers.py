"""The core's shared plugin helpers: analysis, matching, impacts, modal sound, persistence."""

from __future__ import annotations

import json

import numpy as np
import pytest

from musician import Audio, Contact, Excitation, NoteEvent, PluginError
from musician import analysis, matching
from musician.impacts import ImpactDetector
from musician.modal import ModalModel, modal_sound
from musician.persist import load_model, save_model

SR = 44100
BAR = ModalModel.scaled_decays(440.0, (1.0, 2.76, 5.4), (1.0, 0.5, 0.25), 0.3,
                               click_level=0.05, brightness=1.0)


def sine(hz: float, duration_s: float = 0.5, amplitude: float = 1.0) -> Audio:
    t = np.arange(int(duration_s * SR)) / SR
    return Audio((amplitude * np.sin(2 * np.pi * hz * t)).astype(np.float32), SR)


# -- modal --------------------------------------------------------------------------------------


def test_modal_sound_is_seeded_pitched_and_louder_and_brighter_when_harder():
    hits = [Excitation(0.1, 69, 0.3), Excitation(0.6, 69, 1.0)]
    a = modal_sound(hits, 1.2, np.random.default_rng(1), BAR)
    assert a == modal_sound(hits, 1.2, np.random.default_rng(1), BAR)
    assert a != modal_sound(hits, 1.2, np.random.default_rng(2), BAR)
    soft, hard = a.segment(0.12, 0.5).samples, a.segment(0.62, 1.0).samples
    spectrum = np.abs(np.fft.rfft(hard))
    freqs = np.fft.rfftfreq(len(hard), 1 / SR)
    assert abs(freqs[np.argmax(spectrum)] - 440.0) < 5.0

    def centroid(y):
        s = np.abs(np.fft.rfft(y * np.hanning(len(y))))
        return float(np.sum(np.fft.rfftfreq(len(y), 1 / SR) * s) / np.sum(s))

    assert np.sqrt(np.mean(hard ** 2)) > 2.5 * np.sqrt(np.mean(soft ** 2))
    assert centroid(hard) > centroid(soft) * 1.2
    assert modal_sound([Excitation(0.1, 69, 0.0)], 0.5, np.random.default_rng(0), BAR).peak() == 0.0


def test_modal_model_rejects_mismatched_partials():
    with pytest.raises(ValueError):
        ModalModel(440.0, (1.0, 2.0), (1.0,), (0.1, 0.1))


# -- analysis -----------------------------------------------------------------------------------


def test_onsets_of_a_sequence_with_known_onsets_and_the_end_guard():
    truth = [0.2, 0.55, 0.9, 1.3]
    audio = modal_sound([Excitation(t, 69, 0.8) for t in truth] + [Excitation(1.59, 69, 0.8)],
                        1.6, np.random.default_rng(0), BAR)
    onsets = analysis.detect_onsets(audio.samples, SR)
    assert len(onsets) == 4  # the strike 10 ms before the end is dropped
    assert np.max(np.abs(onsets - truth)) < 0.003
    assert len(analysis.detect_onsets(audio.samples, SR, end_guard_s=0.0)) == 5


def test_pitch_and_loudness_at_an_onset():
    assert analysis.f0_at(sine(440.0), 0.0, 100.0, 1000.0) == pytest.approx(440.0, rel=0.01)
    assert np.isnan(analysis.f0_at(sine(440.0, 0.02), 0.0, 100.0, 1000.0))
    assert analysis.loudness_dba_at(sine(1000.0), 0.1) == pytest.approx(-3.0, abs=0.3)
    # A-weighting at 100 Hz is -19.1 dB.
    assert analysis.loudness_dba_at(sine(100.0), 0.1, window_s=0.1) == pytest.approx(-22.1, abs=0.5)
    assert analysis.level_db_at(sine(100.0, amplitude=0.1), 0.1) == pytest.approx(-23.0, abs=0.2)
    assert analysis.loudness_dba_at(Audio.silence(0.5), 0.1) < -100


# -- matching -----------------------------------------------------------------------------------


def test_note_matching_and_metrics():
    ref = [NoteEvent(0.0, 60), NoteEvent(0.5, 62), NoteEvent(1.0, 64)]
    est = [NoteEvent(0.01, 60), NoteEvent(0.52, 61), NoteEvent(2.0, 64)]
    assert matching.match_notes(ref, est) == [(0, 0), (1, 1)]
    assert matching.match_notes(ref, est, with_pitch=True) == [(0, 0)]
    m = matching.note_metrics(ref, est)
    assert m["onset_f1"] == pytest.approx(2 / 3)
    assert m["note_f1"] == pytest.approx(1 / 3)
    assert m["onset_error_ms"] == pytest.approx(15.0)
    perfect = matching.note_metrics(ref, ref)
    assert set(perfect) == set(matching.NOTE_METRIC_SPECS)
    for key, spec in matching.NOTE_METRIC_SPECS.items():
        assert perfect[key] == spec.perfect
    assert matching.note_metrics(ref, [])["onset_f1"] == 0.0


# -- impacts ------------------------------------------------------------------------------------


class ScriptedBackend:
    """Steps through a list of contact forces on body "pad" (1 ms per step)."""

    def __init__(self, forces):
        self.forces, self.i = forces, -1

    def advance(self):
        self.i += 1

    @property
    def time_s(self):
        return self.i * 0.001

    def contacts(self):
        f = self.forces[self.i]
        return [Contact("pad", "stick", (0.0, 0.0, 0.0), f)] if f > 0 else \
            [Contact("other", "floor", (0.0, 0.0, 0.0), 99.0)]


def run_detector(forces, **kwargs):
    backend, detector, impacts = ScriptedBackend(forces), ImpactDetector(("pad",), **kwargs), []
    for _ in forces:
        backend.advance()
        impact = detector.update(backend)
        if impact:
            impacts.append(impact)
    return impacts, detector.finish(backend)


def test_impact_detector_merges_bounces_and_reports_the_peak():
    forces = [0, 0, 5, 20, 8, 0, 3, 0] + [0] * 40 + [0, 7, 7, 7]
    impacts, pending = run_detector(forces, refractory_s=0.03)
    assert len(impacts) == 1  # the bounce 4 ms later is not a second impact (it ended at 0)
    assert impacts[0].onset_s == pytest.approx(0.002)
    assert impacts[0].peak_force_n == 20 and impacts[0].peak_strength == 20
    assert pending is not None and pending.onset_s == pytest.approx(0.049)
    impacts, _ = run_detector([0, 5, 0] + [0] * 40 + [5, 0], refractory_s=0.03)
    assert [round(i.onset_s, 3) for i in impacts] == [0.001, 0.043]


# -- persistence --------------------------------------------------------------------------------


def test_model_files_round_trip_and_refuse_missing_foreign_corrupt_and_old(tmp_path):
    path = tmp_path / "m.json"
    save_model(path, "toy/map", {"x": np.arange(3.0), "n": np.int64(2)})
    assert load_model(path, "toy/map", required=("x",)) == {"x": [0.0, 1.0, 2.0], "n": 2}
    with pytest.raises(PluginError, match="no model file"):
        load_model(tmp_path / "none.json", "toy/map")
    with pytest.raises(PluginError, match="not a 'other/map' model"):
        load_model(path, "other/map")
    with pytest.raises(PluginError, match="version 1"):
        load_model(path, "toy/map", versions=(2,))
    with pytest.raises(PluginError, match="lacks y"):
        load_model(path, "toy/map", required=("y",))
    (tmp_path / "bad.json").write_bytes(b"\x80not json{")
    with pytest.raises(PluginError, match="not valid JSON"):
        load_model(tmp_path / "bad.json", "toy/map")
    with pytest.raises(PluginError, match="cannot be saved as JSON"):
        save_model(tmp_path / "obj.json", "toy/map", {"f": object()})
    assert json.loads(path.read_text())["format"] == "toy/map"


def test_loudness_less_the_ringing_before_an_onset():
    ringing = sine(600.0, 1.0, amplitude=0.5).samples
    new = np.zeros_like(ringing)
    new[22050:] = sine(1000.0, 0.5, amplitude=0.1).samples[:22050]
    audio = Audio(ringing + new, SR)
    alone = analysis.loudness_dba_at(Audio(new, SR), 0.5)
    assert analysis.loudness_dba_at(audio, 0.5) > alone + 10  # the ringing dominates
    assert analysis.loudness_dba_at(audio, 0.5, less_before_s=0.02) == pytest.approx(alone, abs=1.0)


def test_spectral_rise_names_a_soft_note_over_a_loud_ringing_one():
    t = np.arange(SR) / SR
    ringing = 0.5 * np.sin(2 * np.pi * 600.0 * t) * np.exp(-t / 2.0)
    new = np.where(t >= 0.5, 0.05 * np.sin(2 * np.pi * 1000.0 * (t - 0.5)), 0.0)
    rise = analysis.spectral_rise_at(Audio((ringing + new).astype(np.float32), SR), 0.5, 100, 5000)
    assert rise.peak_hz == pytest.approx(1000.0, abs=5.0) and rise.peak_rise_db > 20
    assert rise.new_dba == pytest.approx(analysis.loudness_dba_at(sine(1000.0, amplitude=0.05), 0.1), abs=1.5)
    decay = analysis.spectral_rise_at(Audio(ringing.astype(np.float32), SR), 0.5, 100, 5000)
    assert decay.new_dba < rise.new_dba - 20  # a ringing note that only decays adds nothing
