"""``musician render``: a MIDI score through a plugin's audio model to a WAV file."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from musician import NoteEvent, Score
from musician.audio_io import read_audio, write_score

from conftest import toy_source, write_distribution


def musician(env, *args):
    return subprocess.run([sys.executable, "-m", "musician.cli", *args], env=env,
                          capture_output=True, text=True, timeout=120)


def test_render_writes_the_score_through_the_audio_model(tmp_path):
    root = write_distribution(tmp_path / "site", "toy-bells", {"bell": "toy_bell_render"},
                              {"toy_bell_render": toy_source()})
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
    pitch = 69  # the toy bell's one note (A4, 440 Hz)
    score = write_score(tmp_path / "two.mid", Score((NoteEvent(0.5, pitch, 100, 0.5),
                                                     NoteEvent(1.5, pitch, 40, 0.5))))
    out = tmp_path / "out" / "two.wav"
    result = musician(env, "render", "--plugin", "bell", "--score", str(score), "-o", str(out),
                      "--tail", "0.5")
    assert result.returncode == 0, result.stderr
    audio = read_audio(out)
    assert abs(audio.duration_s - 2.5) < 0.01
    y = audio.samples
    loud, soft = (np.abs(y[int(t * 44100):int((t + 0.3) * 44100)]).max() for t in (0.5, 1.5))
    assert np.abs(y[:int(0.49 * 44100)]).max() == 0.0 and loud > 2 * soft > 0  # velocity heard
    spectrum = np.abs(np.fft.rfft(y))
    assert abs(np.argmax(spectrum) * 44100 / len(y) - 440.0) < 3.0

    foreign = write_score(tmp_path / "c4.mid", Score((NoteEvent(0.0, 60, 100, 0.5),)))
    result = musician(env, "render", "--plugin", "bell", "--score", str(foreign), "-o",
                      str(tmp_path / "c4.wav"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith("error: TargetError: ")  # as plan() says it, not an audio error
    assert "C4 (60)" in result.stderr and "A4" in result.stderr
    assert not (tmp_path / "c4.wav").exists()
