"""Audio files (``musician.audio_io``): what a user gets when the disk is full, the audio is
louder than full scale, or a file's channels cancel when mixed to mono."""

from __future__ import annotations

import errno
import logging

import numpy as np
import pytest
import soundfile as sf

from musician.audio_io import read_audio, write_audio
from musician.errors import AudioInputError, OutputError
from musician.types import Audio


class _FullDisk:
    """A file opened for writing on a full disk: every write fails with ENOSPC."""

    def __init__(self, *args, **kwargs) -> None:
        pass

    def __enter__(self) -> "_FullDisk":
        return self

    def __exit__(self, *exc) -> None:
        return None

    def write(self, data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("suffix", [".wav", ".flac"])
def test_a_full_disk_is_named_and_leaves_nothing_behind(tmp_path, monkeypatch, suffix):
    """libsndfile writing to a full disk fails with "System error" (a RuntimeError, which the
    command line took for a bug); the audio is now encoded in memory and written by Python, whose
    error names the cause."""
    monkeypatch.setattr("musician.audio_io.open", _FullDisk, raising=False)
    with pytest.raises(OutputError, match="No space left on device"):
        write_audio(tmp_path / f"take{suffix}", Audio(np.zeros(44100, np.float32), 44100))
    assert list(tmp_path.iterdir()) == []


def test_audio_beyond_full_scale_is_clipped_with_one_warning_that_counts(tmp_path, caplog):
    y = 0.5 * np.sin(np.arange(1000) * 0.1)
    y[100:110] = 2.0
    with caplog.at_level(logging.WARNING, logger="musician.audio_io"):
        write_audio(tmp_path / "loud.wav", Audio(y.astype(np.float32), 44100))
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and "10 samples beyond full scale (peak 2) were clipped" in said[0]
    written, _ = sf.read(str(tmp_path / "loud.wav"))
    assert written.max() == pytest.approx(1.0) and np.allclose(written[:100], y[:100], atol=1e-6)


def test_audio_within_full_scale_is_written_without_a_warning(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="musician.audio_io"):
        write_audio(tmp_path / "ok.flac", Audio(np.full(100, 0.25, np.float32), 44100))
    assert not caplog.records


def test_a_stereo_file_whose_channels_cancel_is_named_for_it_not_called_silent(tmp_path):
    y = 0.5 * np.sin(np.arange(22050) * 0.05)
    sf.write(str(tmp_path / "anti.wav"), np.stack([y, -y], axis=1), 22050)
    with pytest.raises(AudioInputError, match="silent when its 2 channels are mixed to mono: they cancel"):
        read_audio(tmp_path / "anti.wav")
    sf.write(str(tmp_path / "quiet.wav"), np.stack([1e-4 * y, 1e-4 * y], axis=1), 22050)
    with pytest.raises(AudioInputError, match=r"is silent \(peak below -60 dBFS\)"):
        read_audio(tmp_path / "quiet.wav")
