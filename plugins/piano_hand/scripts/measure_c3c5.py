"""Issue 14's two-octave requirement, measured: the hand on its rail with ``keys = "C3-C5"``
hears a held-out C3-C5 set (``dev_c3c5`` for tuning, ``test_s10_c3c5`` only reported; the retired
``test_c3c5`` after three scorings; 60-100 BPM)
once and replays it, over several seeds; prints each seed's figures and the mean with its 95 %
t interval (:func:`musician.stats.summarise`), and writes them as ``summary.json`` in ``--out``.

(``musician sweep`` runs a file target without its score and ``musician verify`` only the
plugin's default target, so neither can score these sets.) Each seed is one
``musician run --plugin piano_hand --set keys=C3-C5 ... --target SET.flac --score SET.mid``
into ``--out/seed=N``, ``--workers`` of them side by side::

    python plugins/piano_hand/scripts/measure_c3c5.py --set test_s10_c3c5 --seeds 0-4 --workers 2 \\
        --out /work/verify/piano_c3c5 [--override babbling_s=240 ...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "musician_piano_hand" / "data" / "heldout"
METRICS = ("note_accuracy", "onset_time_diff_ms", "intensity_accuracy", "percept_note_accuracy",
           "percept_intensity_accuracy", "cv_note_accuracy", "cv_intensity_accuracy",
           "notes_performed", "notes_in_score")
TARGETS = {"note_accuracy": (">=", 0.95), "onset_time_diff_ms": ("<=", 60.0),
           "intensity_accuracy": (">=", 0.75)}
"""Issue 14's requirement on held-out C3-C5 melodies."""
CONFIG = ("keys=C3-C5", "babbling_s=240", "cv_folds=2")
"""The two-octave configuration: 240 s of babbling (30 s per hand position, 8 positions) and
2 cross-validation folds (the reported CV figures only; the networks are trained on all)."""


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def run_seed(seed: int, name: str, out: Path, overrides: list[str]) -> dict:
    """One ``musician run`` (niced); its metrics.json."""
    run_dir = out / f"seed={seed}"
    merged = dict(item.partition("=")[::2] for item in (*CONFIG, *overrides))  # an override wins
    sets = [a for key, value in merged.items() for a in ("--set", f"{key}={value}")]
    cmd = ["nice", sys.executable, "-m", "musician.cli", "run", "--plugin", "piano_hand", "--quiet",
           *sets, "--seed", str(seed), "--target", str(DATA / f"{name}.flac"),
           "--score", str(DATA / f"{name}.mid"), "--out", str(run_dir), "--force"]
    subprocess.run(cmd, check=True)
    return json.loads((run_dir / "metrics.json").read_text())


def main() -> None:
    from musician.stats import summarise

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", dest="name", default="dev_c3c5",
                        choices=["dev_c3c5", "test_c3c5", "test_s10_c3c5"])
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--override", action="append", default=[], help="KEY=VALUE (repeatable)")
    args = parser.parse_args()
    seeds = _seeds(args.seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(args.workers) as pool:
        results = list(pool.map(lambda s: run_seed(s, args.name, args.out, args.override), seeds))
    rows = {k: [r.get(k) for r in results] for k in METRICS}
    print("seed  " + "  ".join(f"{k[:18]:>18s}" for k in METRICS))
    for seed, r in zip(seeds, results):
        print(f"{seed:4d}  " + "  ".join(f"{r.get(k, float('nan')):18.3f}" for k in METRICS))
    summary = {}
    for k, values in rows.items():
        s = summarise([v for v in values if v is not None])
        summary[k] = s.__dict__
        if k in TARGETS and s.mean is not None:
            op, bound = TARGETS[k]
            ok = s.mean >= bound if op == ">=" else s.mean <= bound
            ci = (f"95 % CI {s.ci_low:.3f}-{s.ci_high:.3f}" if s.ci_low is not None
                  else "no CI")  # one seed: no interval
            print(f"{k}: {s.mean:.3f} ({ci}, n={s.n}), "
                  f"target {op} {bound}: {'met' if ok else 'NOT met'}")
    (args.out / "summary.json").write_text(json.dumps(
        {"set": args.name, "seeds": seeds, "config": [*CONFIG, *args.override],
         "per_seed": results, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
