"""Seconds of ``musician transcribe`` work per 10 s of audio (issue 13 target: under 1 s).

Run: ``.venv/bin/python benchmarks/bench_transcribe.py [--repeats N] [--set NAME=VALUE ...]``
(``--set`` overrides a :class:`~musician.hearing.HearingSettings` field, a number or true/false,
e.g. ``--set reattack_flux_db=5``).

Transcribes every melody fixture of ``tests/fixtures/hearing`` (about 150 s of audio, six
instruments) in one process, as the command does after reading the file: wall time and CPU time
(this process only, so a machine shared with other jobs shows in the wall figure, not the CPU one),
best of ``--repeats`` rounds, per 10 s of audio. Reading the file and importing librosa (about a
second, once per command) are left out; the first round also warms up numba's compiled code.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "hearing"


def main() -> None:
    import dataclasses

    from musician.audio_io import read_audio
    from musician.hearing import HearingSettings, transcribe

    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a HearingSettings field (a number or true/false)")
    args = parser.parse_args()
    fields = {f.name for f in dataclasses.fields(HearingSettings)}
    changes: dict[str, float | bool] = {}
    for item in args.set:
        name, _, value = item.partition("=")
        if name not in fields or not value:
            parser.error(f"--set {item!r}: expected NAME=VALUE with NAME a HearingSettings field")
        changes[name] = value.lower() == "true" if value.lower() in ("true", "false") else float(value)
    settings = HearingSettings(**changes)
    audios = [read_audio(p) for p in sorted(FIXTURES.glob("*.flac"))]
    seconds = sum(a.duration_s for a in audios)
    transcribe(audios[0], settings)  # warm-up: numba compiles pYIN's Viterbi decoder once per process
    best_wall = best_cpu = float("inf")
    for _ in range(args.repeats):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for audio in audios:
            transcribe(audio, settings)
        best_wall = min(best_wall, time.perf_counter() - wall0)
        best_cpu = min(best_cpu, time.process_time() - cpu0)
    print(f"{len(audios)} files, {seconds:.1f} s of audio at 44.1 kHz")
    print(f"wall: {10 * best_wall / seconds:.3f} s per 10 s of audio")
    print(f"CPU:  {10 * best_cpu / seconds:.3f} s per 10 s of audio (target < 1 s)")


if __name__ == "__main__":
    main()
