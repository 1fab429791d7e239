"""Reading and writing audio (WAV/FLAC, soundfile) and scores (MIDI, pretty_midi).

Stereo input is mixed down and other sample rates are resampled, each with a logged line.
Missing, corrupt, empty or silent input raises :class:`~musician.errors.AudioInputError`.
Writes are atomic: a file appears complete under its final name or not at all.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from musician import dsp
from musician.errors import AudioInputError, OutputError, exception_line, file_problem
from musician.types import DEFAULT_SAMPLE_RATE, Audio, NoteEvent, Score

log = logging.getLogger(__name__)

MIN_SAMPLE_RATE = 4000
"""Hz: the lowest sample rate read (below it a file holds no audible sound: 2 kHz at most)."""
MAX_SAMPLE_RATE = 768_000
"""Hz: the highest sample rate read (the highest of studio converters; a header claiming more is
damaged, and resampling it would leave a few samples)."""


def check_sample_rate(path: str | Path, rate: int) -> None:
    """AudioInputError if audio file ``path`` is sampled at ``rate`` Hz outside
    [:data:`MIN_SAMPLE_RATE`, :data:`MAX_SAMPLE_RATE`]."""
    if rate < MIN_SAMPLE_RATE:
        raise AudioInputError(f"audio file {str(path)!r} is sampled at {rate} Hz; at least "
                              f"{MIN_SAMPLE_RATE} Hz is needed to hold audible sound",
                              hint="record or export it at 44.1 kHz")
    if rate > MAX_SAMPLE_RATE:
        raise AudioInputError(f"audio file {str(path)!r} is sampled at {rate} Hz; at most "
                              f"{MAX_SAMPLE_RATE} Hz is read (is its header damaged?)",
                              hint="record or export it at 44.1 kHz")


def read_audio(path: str | Path, sample_rate: int = DEFAULT_SAMPLE_RATE,
               allow_silent: bool = False) -> Audio:
    """Read a WAV or FLAC file as float32 mono at ``sample_rate`` Hz."""
    import soundfile as sf

    path = Path(path)
    problem = file_problem(path)
    if problem:
        raise AudioInputError(f"audio file {str(path)!r} {problem}", hint="give a WAV or FLAC file")
    try:
        data, rate = sf.read(str(path), dtype="float32", always_2d=True)
    except Exception as exc:  # soundfile raises LibsndfileError, RuntimeError, TypeError...
        raise AudioInputError(f"audio file {str(path)!r} cannot be read: "
                              f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
                              hint="is it a valid WAV or FLAC file?") from None
    if data.shape[0] == 0:
        raise AudioInputError(f"audio file {str(path)!r} is empty (0 samples)")
    if data.shape[1] > 1:
        log.info("%s: mixed %d channels down to mono", path.name, data.shape[1])
    if not np.all(np.isfinite(data)):  # before resampling, which refuses them with a traceback
        raise AudioInputError(f"audio file {str(path)!r} contains NaN or infinite samples")
    check_sample_rate(path, rate)
    samples = data.mean(axis=1).astype(np.float32)
    peak = float(np.max(np.abs(samples)))
    if peak > 1.0:
        log.warning("audio file %s has samples beyond full scale (peak %.3g): its levels in dBFS "
                    "are not comparable to a recording's", path, peak)
    if rate != sample_rate:
        import librosa

        log.info("%s: resampled from %d Hz to %d Hz", path.name, rate, sample_rate)
        samples = librosa.resample(samples, orig_sr=rate, target_sr=sample_rate).astype(np.float32)
    if not allow_silent and dsp.is_silent(samples):
        if data.shape[1] > 1 and not dsp.is_silent(data.reshape(-1)):
            raise AudioInputError(f"audio file {str(path)!r} is silent when its {data.shape[1]} "
                                  "channels are mixed to mono: they cancel",
                                  hint="give one channel of it, or a mono file")
        raise AudioInputError(f"audio file {str(path)!r} is silent (peak below -60 dBFS)",
                              hint="record or choose a file with sound in it")
    return Audio(samples, sample_rate)


def write_audio(path: str | Path, audio: Audio) -> Path:
    """Write audio as WAV (or FLAC by suffix) atomically; samples are clipped to [-1, 1], with
    one warning that counts them. The file is encoded in memory and written by Python, so that a
    full disk is an :class:`~musician.errors.OutputError` (libsndfile's own writes fail with
    "System error", which names no cause)."""
    import io

    import soundfile as sf

    path = Path(path)
    fmt = "FLAC" if path.suffix.lower() == ".flac" else "WAV"
    subtype = "PCM_24" if fmt == "FLAC" else "FLOAT"
    samples = audio.samples
    beyond = int(np.count_nonzero(samples > 1.0)) + int(np.count_nonzero(samples < -1.0))
    if beyond:  # (no copy of the samples unless some must be clipped)
        log.warning("%s: %d samples beyond full scale (peak %.3g) were clipped to it", path.name,
                    beyond, max(float(samples.max()), -float(samples.min())))
        samples = np.clip(samples, -1.0, 1.0)
    encoded = io.BytesIO()
    sf.write(encoded, samples, audio.sample_rate, format=fmt, subtype=subtype)

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write(encoded.getbuffer())

    return atomic_write(path, _write)


def read_score(path: str | Path) -> Score:
    """Read a MIDI file into a :class:`Score` (all non-drum notes, onsets in seconds)."""
    import pretty_midi

    path = Path(path)
    problem = file_problem(path)
    if problem:
        raise AudioInputError(f"MIDI file {str(path)!r} {problem}")
    try:
        midi = pretty_midi.PrettyMIDI(str(path))
    except Exception as exc:
        raise AudioInputError(f"MIDI file {str(path)!r} cannot be read: {type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")) from None
    notes = [NoteEvent(float(n.start), int(n.pitch), float(n.velocity), float(n.end - n.start))
             for inst in midi.instruments if not inst.is_drum for n in inst.notes]
    if not notes:
        raise AudioInputError(f"MIDI file {str(path)!r} holds no notes")
    return Score(tuple(notes))


def write_score(path: str | Path, score: Score, program: int = 0, tempo_bpm: float = 120.0) -> Path:
    """Write a score as a one-track MIDI file atomically."""
    import pretty_midi

    midi = pretty_midi.PrettyMIDI(initial_tempo=tempo_bpm)
    inst = pretty_midi.Instrument(program=program)
    for n in score:
        if n.pitch is None:
            continue
        end = n.onset_s + (n.duration_s if n.duration_s > 0 else 0.25)
        velocity = int(np.clip(round(n.velocity), 1, 127))
        inst.notes.append(pretty_midi.Note(velocity, int(n.pitch), float(n.onset_s), float(end)))
    midi.instruments.append(inst)
    return atomic_write(Path(path), lambda tmp: midi.write(str(tmp)))


def default_file_mode() -> int:
    """The mode a new file gets from ``open()`` under the current umask (0644 under 022)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write) -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file to ``path``.

    The file gets the permissions of any other new file (``mkstemp`` alone would leave 0600).
    An :class:`OSError` on the way (a folder that cannot be made, a read-only place, a full disk)
    is an :class:`~musician.errors.OutputError` naming ``path``; ``path`` is then left as it was.
    """
    path = Path(path)
    tmp: Path | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix,
                                        dir=path.parent)
        os.close(fd)
        tmp = Path(tmp_name)
        write(tmp)
        os.chmod(tmp, default_file_mode())
        os.replace(tmp, path)
    except OSError as exc:
        blocker = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
        cause = (f"{str(blocker)!r} is a file, not a folder" if blocker is not None
                 else exc.strerror or exception_line(exc))
        raise OutputError(f"cannot write {str(path)!r}: {cause}",
                          hint="choose a path in a folder you can write") from None
    finally:
        if tmp is not None and tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write text atomically (UTF-8)."""
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
