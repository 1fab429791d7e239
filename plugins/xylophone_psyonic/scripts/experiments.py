"""The paper's five experiments (Sec. V): one ``musician run`` each, then a table of the metrics.

thumb low (amp043_05), thumb high (amp065_015), thumb-wrist low (amp045_025), thumb-wrist high
(amp06_013) and thumb-wrist double hit (double06), with the default configuration and seed.

Run: ``.venv/bin/python plugins/xylophone_psyonic/scripts/experiments.py --out runs/xylophone``
(add ``--set key=value`` to pass overrides to every run, ``--only NAME`` for some of them).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "musician_xylophone_psyonic" / "data"
EXPERIMENTS = (
    ("thumb_low", "thumb", "amp043_05.wav"),
    ("thumb_high", "thumb", "amp065_015.wav"),
    ("thumb_wrist_low", "thumb_wrist", "amp045_025.wav"),
    ("thumb_wrist_high", "thumb_wrist", "amp06_013.wav"),
    ("thumb_wrist_double", "thumb_wrist", "double06.wav"),
)
KEYS = ("amplitude_error", "timing_error_ms", "hit_count_accuracy", "dtw_shape_distance",
        "mean_strikes", "peak_amplitude_mean", "peak_amplitude_reference", "train_episodes",
        "env_steps")


def main() -> int:
    parser = argparse.ArgumentParser(description="run the paper's five experiments")
    parser.add_argument("--out", type=Path, default=Path("runs/xylophone_experiments"))
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", action="append", default=[])
    args = parser.parse_args()
    musician = str(Path(sys.executable).with_name("musician"))
    rows = []
    for name, control, wav in EXPERIMENTS:
        if args.only and name not in args.only:
            continue
        run_dir = args.out / name
        cmd = [musician, "run", "--plugin", "xylophone_psyonic", "--target", str(DATA / wav),
               "--seed", str(args.seed), "--out", str(run_dir), "--quiet"]
        settings = dict(item.partition("=")[::2] for item in [f"control={control}", *args.sets])
        for key, value in settings.items():  # a --set of control replaces the experiment's
            cmd += ["--set", f"{key}={value}"]
        start = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - start
        metrics = json.loads((run_dir / "metrics.json").read_text())
        rows.append({"experiment": name, "target": wav, "wall_s": round(wall, 1),
                     **{k: metrics.get(k) for k in KEYS}})
        print(json.dumps(rows[-1]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
    header = ["experiment", "amplitude_error", "timing_error_ms", "hit_count_accuracy",
              "dtw_shape_distance", "mean_strikes", "wall_s"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        cells = [f"{row[h]:.3f}" if isinstance(row[h], float) else str(row[h]) for h in header]
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
