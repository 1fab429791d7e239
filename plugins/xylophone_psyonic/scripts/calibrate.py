"""Calibrate the xylophone's modal audio model against the real recordings of key B.

Measures on every single strike of the paper's recordings (``../shared/data/xylophone_psyonic``):
the fundamental (pitch), the partials' frequency ratios, their decay rates (exponential fit of
each partial's Hilbert envelope) and their amplitudes at the onset, and the peak amplitude of each
strike. The model takes the mean ratios and decay rates, and partial weights ``phi`` that
reproduce the mean onset spectrum at the reference impact speed; its output gain maps the
reference speed to the middle of the recorded peak range. Writes
``musician_xylophone_psyonic/data/calibration.json`` with the measured figures, the model and the
model's own figures (pitch, decays and peak amplitude over the simulated robot's speed range).

Run: ``.venv/bin/python plugins/xylophone_psyonic/scripts/calibrate.py``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PACKAGE = HERE.parent / "musician_xylophone_psyonic"
RECORDINGS = ("amp043_05.wav", "amp065_015.wav", "amp045_025.wav", "amp06_013.wav", "double06.wav")
PARTIAL_SEARCH_HZ = (1989.0, 5373.0, 8720.0, 10072.0, 10411.0)
"""Approximate partial frequencies seen in the spectra of the recordings (searched +-2 %)."""
from musician_xylophone_psyonic.audio import REFERENCE_SPEED_M_S as V_REF_M_S  # noqa: E402
"""Reference impact speed: a medium-hard strike of the simulated hand (its hardest thumb-only
strike, -20 deg twice from rest, reaches about 3.4 m/s)."""
PEAK_AT_V_REF = 0.5
"""Peak amplitude of a strike at the reference speed: the middle of the recorded 0.43..0.67."""


def band_envelope(y: np.ndarray, sr: int, f_hz: float, width_hz: float) -> np.ndarray:
    """Hilbert envelope of ``y`` band-passed to ``f_hz +- width_hz`` (FFT mask)."""
    from scipy.signal import hilbert

    spectrum = np.fft.rfft(y)
    freqs = np.fft.rfftfreq(len(y), 1.0 / sr)
    spectrum[(freqs < f_hz - width_hz) | (freqs > f_hz + width_hz)] = 0.0
    return np.abs(hilbert(np.fft.irfft(spectrum, n=len(y))))


def measure_strike(y: np.ndarray, sr: int, onset_s: float, end_s: float) -> dict:
    """Pitch, partial ratios, decay rates, onset amplitudes and peak of one strike."""
    a, b = int(onset_s * sr), int(end_s * sr)
    seg = y[a:b]
    window = np.hanning(len(seg))
    n_fft = 1 << int(np.ceil(np.log2(len(seg) * 4)))
    spectrum = np.abs(np.fft.rfft(seg * window, n=n_fft))
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
    partials = []
    for guess in PARTIAL_SEARCH_HZ:
        band = (freqs > guess * 0.98) & (freqs < guess * 1.02)
        k = np.flatnonzero(band)[np.argmax(spectrum[band])]
        # parabolic interpolation of the peak bin
        l, c, r = np.log(spectrum[k - 1:k + 2] + 1e-12)
        delta = 0.5 * (l - r) / (l - 2 * c + r)
        f = float(freqs[k] + delta * (freqs[1] - freqs[0]))
        env = band_envelope(y[a:b], sr, f, 60.0)
        t = np.arange(len(env)) / sr
        fast = f > 3000
        fit_from, fit_to = (0.005, 0.12) if fast else (0.08, 1.2)
        sel = (t >= fit_from) & (t <= min(fit_to, t[-1]))
        slope, intercept = np.polyfit(t[sel], np.log(env[sel] + 1e-9), 1)
        partials.append({"freq_hz": f, "decay_per_s": float(-slope),
                         "onset_amplitude": float(np.exp(intercept))})
    f1 = partials[0]["freq_hz"]
    return {"fundamental_hz": f1, "ratios": [p["freq_hz"] / f1 for p in partials],
            "decay_per_s": [p["decay_per_s"] for p in partials],
            "onset_amplitude": [p["onset_amplitude"] for p in partials],
            "peak": float(np.max(np.abs(y[a:min(b, a + int(0.1 * sr))])))}


def strikes_of(name: str, y: np.ndarray, sr: int) -> list[tuple[float, float]]:
    """(onset, end) of each strike of a recording (double06 holds two)."""
    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.percepts import detect_strikes

    onsets = [float(t) - 0.002 for t in detect_strikes(y, sr, XylophoneConfig()).times_s]
    ends = onsets[1:] + [len(y) / sr]
    return [(max(0.0, o), e - 0.02) for o, e in zip(onsets, ends)]


def main() -> int:
    import soundfile as sf

    sys.path.insert(0, str(HERE.parent))
    data_dir = PACKAGE / "data"
    measured = []
    for name in RECORDINGS:
        y, sr = sf.read(str(data_dir / name), dtype="float64")
        for i, (onset, end) in enumerate(strikes_of(name, y, sr)):
            m = measure_strike(y, sr, onset, end)
            m.update({"recording": name, "strike": i, "onset_s": onset})
            measured.append(m)
    ratios = np.mean([m["ratios"] for m in measured], axis=0)
    decays = np.median([m["decay_per_s"] for m in measured], axis=0)
    onset_spectrum = np.exp(np.mean(np.log([m["onset_amplitude"] for m in measured]), axis=0))
    f1 = float(np.mean([m["fundamental_hz"] for m in measured]))
    model = {"fundamental_hz": f1, "ratios": ratios.tolist(), "decay_per_s": decays.tolist(),
             "phi": [1.0] * len(ratios), "gain": 1.0}
    (data_dir / "calibration.json").write_text(json.dumps({"model": model}), encoding="utf-8")

    from musician_xylophone_psyonic import audio

    audio.load_calibration.cache_clear()
    modulus = 4.0e9
    tau = audio.hertz_contact_s(V_REF_M_S, modulus)
    h = audio.brightness(f1 * ratios, tau)
    phi = onset_spectrum / onset_spectrum[0] / (h / h[0])
    model["phi"] = phi.tolist()
    model["gain"] = 1.0
    (data_dir / "calibration.json").write_text(json.dumps({"model": model}), encoding="utf-8")
    audio.load_calibration.cache_clear()

    def model_peak(speed: float, gain: float) -> float:
        model["gain"] = gain
        cal = audio.ModalCalibration(f1, tuple(ratios), tuple(decays), tuple(phi), gain)
        modes = audio.BarModes((95,), 443.0, modulus, cal)
        y = audio.render(modes, [(0.01, 95, speed)], [], 0.3, 44100, 0.0)
        return float(np.max(np.abs(y)))

    gain = PEAK_AT_V_REF / model_peak(V_REF_M_S, 1.0)
    model["gain"] = gain
    speeds = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    report = {
        "source": "../shared/data/xylophone_psyonic (jiaweiz9/Learning-Tone), key B",
        "measured_strikes": measured,
        "measured_summary": {
            "fundamental_hz": f1,
            "ratios": ratios.tolist(),
            "decay_per_s_median": decays.tolist(),
            "t60_s": (6.91 / decays).tolist(),
            "peak_range": [min(m["peak"] for m in measured), max(m["peak"] for m in measured)],
            "onset_spectrum_rel_db": (20 * np.log10(onset_spectrum / onset_spectrum[0])).tolist(),
        },
        "model": model,
        "model_figures": {
            "v_ref_m_s": V_REF_M_S, "peak_at_v_ref": PEAK_AT_V_REF, "mallet_modulus_pa": modulus,
            "hertz_contact_ms_at": {str(v): 1000 * audio.hertz_contact_s(v, modulus) for v in speeds},
            "peak_at_speed": {str(v): model_peak(v, gain) for v in speeds},
            "tuning": "A4 = 443 Hz: B6 = 1989 Hz",
        },
    }
    (data_dir / "calibration.json").write_text(json.dumps(report, indent=1), encoding="utf-8")
    audio.load_calibration.cache_clear()
    s = report["measured_summary"]
    print(f"fundamental {s['fundamental_hz']:.1f} Hz; ratios {np.round(s['ratios'], 3).tolist()}")
    print(f"decay 1/s {np.round(s['decay_per_s_median'], 2).tolist()}; T60 s {np.round(s['t60_s'], 2).tolist()}")
    print(f"recorded peaks {np.round(s['peak_range'], 3).tolist()}; onset spectrum dB "
          f"{np.round(s['onset_spectrum_rel_db'], 1).tolist()}")
    print("model peak by speed:", {k: round(v, 3) for k, v in report["model_figures"]["peak_at_speed"].items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
