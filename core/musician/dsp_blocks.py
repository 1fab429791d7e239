"""A long recording's power spectrogram a block of frames at a time (memory-lean).

:func:`musician.dsp.stft_power` of two minutes of audio holds a few hundred MB at once (the complex
STFT, its magnitude, its square, a float32 copy). :func:`stft_power_blocks` yields the same
spectrogram in column blocks of ``block_frames`` frames, each block the same numbers as the
matching columns of :func:`musician.dsp.stft_power` (the same ``librosa.stft`` framing, window
and arithmetic per frame), so a caller that only reduces the spectrogram (band sums, a filterbank)
never holds the whole of it.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

BLOCK_FRAMES = 512
"""Frames per block (about 2-4 MB of float32 power at 1025-2049 bins): small enough to stay in
a core's cache hierarchy, large enough that the per-block calls cost little."""


def n_stft_frames(n_samples: int, hop_length: int) -> int:
    """Frames of a centred STFT (``librosa.stft(center=True)``) of ``n_samples`` samples."""
    return 1 + int(n_samples) // int(hop_length)


def stft_power_blocks(y: np.ndarray, n_fft: int = 2048, hop_length: int = 512,
                      block_frames: int = BLOCK_FRAMES,
                      window: str = "hann") -> Iterator[tuple[int, np.ndarray]]:
    """``(first frame, S[:, first:first + k])`` blocks of ``S = |STFT(y)|^2`` (float32,
    n_fft // 2 + 1 bins), equal to the columns of :func:`musician.dsp.stft_power` (centred frames,
    zero padding as ``librosa.stft``'s default)."""
    import librosa

    y = np.asarray(y, np.float32)
    half = n_fft // 2
    padded = np.pad(y, (half, half), mode="constant")
    total = n_stft_frames(len(y), hop_length)
    for first in range(0, total, block_frames):
        last = min(total, first + block_frames)
        segment = padded[first * hop_length:(last - 1) * hop_length + n_fft]
        X = librosa.stft(segment, n_fft=n_fft, hop_length=hop_length, window=window, center=False)
        magnitude = np.abs(X)
        yield first, np.square(magnitude, out=magnitude)
