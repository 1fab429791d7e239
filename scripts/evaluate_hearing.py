"""Note F1 and loudness/velocity Spearman of ``musician.hearing.transcribe`` on audio+MIDI pairs.

Usage: ``python scripts/evaluate_hearing.py [--split dev|test|all] [FILES.flac ...]``; each audio
file is scored against the MIDI file of the same stem. Prints one line per file and per instrument
(mean and min F1 over its files, the note F1 pooled over all its files' notes as
``tests/test_hearing.py`` scores it, the pooled loudness/velocity Spearman, and the signed onset
error of its matched notes, heard minus true, in ms: median and 10-90 % quantiles). ``all`` is every
fixture with files: the retired test split's entries (files removed) are left out.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "hearing"


def main() -> None:
    from scipy.stats import spearmanr

    from musician.audio_io import read_audio, read_score
    from musician.hearing import transcribe
    from musician.matching import transcription_f1 as note_f1

    parser = argparse.ArgumentParser()
    parser.add_argument("--split", default="all", choices=("dev", "test", "all"))
    parser.add_argument("files", nargs="*", type=Path)
    args = parser.parse_args()
    files = args.files
    if not files:
        index = json.loads((FIXTURES / "index.json").read_text())
        files = [FIXTURES / f"{stem}.flac" for stem, info in index.items()
                 if info["split"] != "retired" and args.split in ("all", info["split"])]
    groups: dict[str, list] = defaultdict(list)
    for path in files:
        audio = read_audio(path)
        truth = read_score(path.with_suffix(".mid"))
        t0, c0 = time.perf_counter(), time.process_time()
        heard = transcribe(audio)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        f1 = note_f1(truth, heard)
        loud, vel = matched_loudness(truth, heard)
        early = onset_errors_ms(truth, heard)
        rho = spearmanr(loud, vel).statistic if len(loud) > 2 else float("nan")
        print(f"{path.stem:24s} F1 {f1:.3f}  notes {len(heard):2d}/{len(truth):2d}  "
              f"spearman {rho:.3f}  onset {np.median(early) if len(early) else float('nan'):+.1f} ms  "
              f"{wall:.2f} s wall {cpu:.2f} s cpu for {audio.duration_s:.1f} s")
        groups[path.stem.split("_")[0]].append((f1, loud, vel, truth, heard, early))
    for name, rows in groups.items():
        loud = np.concatenate([r[1] for r in rows])
        vel = np.concatenate([r[2] for r in rows])
        pooled = note_f1(joined([r[3] for r in rows]), joined([r[4] for r in rows]))
        print(f"== {name:12s} mean F1 {np.mean([r[0] for r in rows]):.3f}  min F1 "
              f"{min(r[0] for r in rows):.3f}  pooled F1 {pooled:.3f}  "
              f"spearman (pooled) {spearmanr(loud, vel).statistic:.3f}  onset "
              f"{onset_summary(np.concatenate([r[5] for r in rows]))}")


def joined(scores, gap_s: float = 100.0):
    """Melodies one after another, ``gap_s`` (s) apart: one F1 over all their notes."""
    from musician.types import NoteEvent, Score

    return Score(tuple(NoteEvent(n.onset_s + k * gap_s, n.pitch, n.velocity, n.duration_s)
                       for k, score in enumerate(scores) for n in score))


def onset_errors_ms(truth, heard, tolerance_s: float = 0.05) -> np.ndarray:
    """Heard minus true onset (ms) of the notes mir_eval matches (onset ``tolerance_s``, 50
    cents, offsets ignored)."""
    from musician.melody import match_notes

    return np.array([1e3 * (heard[j].onset_s - truth[i].onset_s)
                     for i, j in match_notes(truth, heard, 0, tolerance_s)])


def onset_summary(errors_ms: np.ndarray) -> str:
    """``median (q10 .. q90) ms`` of signed onset errors."""
    if not len(errors_ms):
        return "none matched"
    q10, med, q90 = np.percentile(errors_ms, [10, 50, 90])
    return f"median {med:+.1f} ms ({q10:+.1f} .. {q90:+.1f})"


def matched_loudness(truth, heard, tolerance_s: float = 0.05):
    """Heard loudness (dB) and true velocity of notes matched by onset and pitch."""
    loud, vel = [], []
    for ref in truth:
        best = [h for h in heard if h.pitch == ref.pitch and abs(h.onset_s - ref.onset_s) <= tolerance_s]
        if best:
            loud.append(best[0].loudness_db)
            vel.append(ref.velocity)
    return np.array(loud), np.array(vel)


if __name__ == "__main__":
    main()
