"""Note F1 and speed of the transcriber candidates on the hearing fixtures (issue 13).

Candidates:

* ``pyin``: :func:`musician.hearing.transcribe` as shipped (librosa pYIN + onsets).
* ``crepe-tiny`` / ``crepe-full``: the same onsets and note segmentation with torchcrepe's
  pretrained CREPE (weights in its wheel) as the pitch tracker instead of pYIN.
* ``basic-pitch``: Spotify's pretrained note transcriber, its ONNX model (in its wheel) run by
  onnxruntime, default thresholds.

The last two cannot be project dependencies (basic-pitch pulls TensorFlow 2.15 and pins numpy
1.26; torchcrepe imports torchaudio, none of which loads beside torch 2.13.0): the script runs a candidate
only if it imports. To measure them anyway, unpack their wheels without dependencies into a
folder on PYTHONPATH: ``pip download --no-deps torchcrepe resampy basic-pitch onnxruntime
flatbuffers`` then ``unzip`` each. torchcrepe imports torchaudio for file loading only, and no
torchaudio on the registry loads beside torch 2.13.0, so an empty stand-in module is used.

Usage: ``python benchmarks/compare_transcribers.py [--split dev|test|all] [--only NAME ...]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import types
from pathlib import Path

import numpy as np

FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "hearing"


def crepe_tracker(model: str):
    """A musician.hearing PitchTracker from torchcrepe (16 kHz, periodicity > 0.5 is voiced)."""
    sys.modules.setdefault("torchaudio", types.ModuleType("torchaudio"))
    import torch
    import torchcrepe

    def track(y, sr, hop, s):
        audio = torch.from_numpy(np.asarray(y, np.float32))[None]
        f0, periodicity = torchcrepe.predict(audio, sr, hop_length=int(round(hop)), fmin=s.fmin_hz,
                                             fmax=min(s.fmax_hz, 1975.0), model=model,
                                             decoder=torchcrepe.decode.viterbi,
                                             return_periodicity=True, batch_size=512, device="cpu")
        # CREPE's frames are int(hop * 16000 / sr) samples apart at 16 kHz: put them on ours
        crepe_s = np.arange(f0.shape[1]) * int(hop * 16000 / sr) / 16000
        ours_s = np.arange(1 + len(y) // hop) * hop / sr
        f0 = np.interp(ours_s, crepe_s, f0[0].numpy())
        voiced = np.interp(ours_s, crepe_s, periodicity[0].numpy()) > 0.5
        return f0, voiced

    return track


def basic_pitch_transcribe(path: Path):
    from basic_pitch import inference

    from musician.types import NoteEvent, Score

    _, _, events = inference.predict(str(path), inference.ICASSP_2022_MODEL_PATH)
    return Score(tuple(NoteEvent(float(s), int(p), 127.0 * float(a), float(e - s))
                       for s, e, p, a, _ in events))


def main() -> None:
    from musician.audio_io import read_audio, read_score
    from musician.hearing import note_f1, transcribe

    parser = argparse.ArgumentParser()
    parser.add_argument("--split", default="all", choices=("dev", "test", "all"))
    parser.add_argument("--only", nargs="*", default=None)
    args = parser.parse_args()
    index = json.loads((FIXTURES / "index.json").read_text())
    stems = [k for k, v in index.items()
             if v["split"] != "retired" and args.split in ("all", v["split"])]  # retired: no files
    candidates = {"pyin": lambda path, audio: transcribe(audio)}
    try:
        for model in ("tiny", "full"):
            candidates[f"crepe-{model}"] = (lambda tr: lambda path, audio: transcribe(
                audio, pitch_tracker=tr))(crepe_tracker(model))
    except ImportError as exc:
        print(f"torchcrepe not importable ({exc}); skipped")
    try:
        import basic_pitch.inference  # noqa: F401
        candidates["basic-pitch"] = lambda path, audio: basic_pitch_transcribe(path)
    except ImportError as exc:
        print(f"basic-pitch not importable ({exc}); skipped")
    for name, run in candidates.items():
        if args.only and name not in args.only:
            continue
        f1s, wall, cpu, seconds = {}, 0.0, 0.0, 0.0
        run(FIXTURES / f"{stems[0]}.flac", read_audio(FIXTURES / f"{stems[0]}.flac"))  # warm up
        for stem in stems:
            audio = read_audio(FIXTURES / f"{stem}.flac")
            t0, c0 = time.perf_counter(), time.process_time()
            heard = run(FIXTURES / f"{stem}.flac", audio)
            wall += time.perf_counter() - t0
            cpu += time.process_time() - c0
            seconds += audio.duration_s
            f1s.setdefault(index[stem]["instrument"], []).append(
                note_f1(read_score(FIXTURES / f"{stem}.mid"), heard))
        per = "  ".join(f"{k} {np.mean(v):.3f}" for k, v in f1s.items())
        print(f"{name:12s} mean F1 {np.mean([f for v in f1s.values() for f in v]):.3f}  [{per}]  "
              f"{10 * wall / seconds:.2f} s wall, {10 * cpu / seconds:.2f} s CPU per 10 s",
              flush=True)


if __name__ == "__main__":
    main()
