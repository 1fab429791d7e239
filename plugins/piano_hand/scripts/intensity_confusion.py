"""Confusion tables of ``intensity_dump.py`` files (development sets): score -> heard -> played.

Per dump: played and heard intensity accuracy, notes heard in the wrong class, notes played off
their planned class, the fit of the heard velocity (dB) against the score's (its slope: how much
wider the heard dynamics spread; its residual), the played velocity against the planned one (the
class's middle, 40 / 61 / 86 / 112) and the replay's spread (trial-to-trial noise). Then the
tables over all dumps: score level -> heard class, planned class -> played level, score level ->
played level; per key; and how many wrong notes lie within 1 dB of a bin edge.

Run from the repository root::

    python plugins/piano_hand/scripts/intensity_confusion.py DUMP.json ...
    SET=dev2 python plugins/piano_hand/scripts/intensity_confusion.py DUMP.json ...   # heard only
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

NAMES = ["pp/p", "mp", "mf", "f/ff"]


def _fail(message: str) -> None:
    """One error line on stderr, exit code 2."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def main() -> None:
    from musician.types import NoteEvent

    from musician_piano_hand.evaluator import VELOCITY_BIN_EDGES, match_notes, velocity_level
    from musician_piano_hand.percepts import INTENSITY_VELOCITY

    def events(d):
        return [NoteEvent(x["t"], x["pitch"], x["v"], 0.0, x["cls"], x["db"]) for x in d]

    extra = os.environ.get("SET")
    if not sys.argv[1:]:
        _fail("give one or more intensity_dump.py files")
    dumps = []
    for path in sys.argv[1:]:
        try:
            d = json.load(open(path))
        except (OSError, ValueError) as exc:
            _fail(f"{path}: not an intensity_dump.py file ({exc})")
        if extra and extra not in d.get("extra", {}):
            _fail(f"{path} heard no set {extra!r} (it holds: {', '.join(d.get('extra', {})) or 'none'})")
        dumps.append(d)
    heard_t, exec_t, total_t = (np.zeros((4, 4), int) for _ in range(3))
    rows = []  # pitch, score v, score level, heard v, heard class, played level (-1: none)
    for d in dumps:
        src = d["extra"][extra] if extra else d
        score, heard = events(src["score"]), events(src["heard"])
        played = events(d["played1"]) if not extra else []
        replay = events(d["played2"]) if not extra else []
        hp = dict(match_notes(score, heard))
        pp, rp = dict(match_notes(score, played)), dict(match_notes(score, replay))
        n_heard_wrong = n_exec = ok_played = ok_heard = 0
        execution, trial, sv, hv = [], [], [], []
        for i, n in enumerate(score):
            level = velocity_level(n.velocity)
            h = heard[hp[i]] if i in hp else None
            p = played[pp[i]] if i in pp else None
            hc = int(h.intensity) if h is not None else -1
            pl = velocity_level(p.velocity) if p is not None else -1
            if h is not None:
                heard_t[level, hc] += 1
                sv.append(n.velocity)
                hv.append(h.velocity)
            if p is not None:
                total_t[level, pl] += 1
            if h is not None and p is not None:
                exec_t[hc, pl] += 1
                execution.append(p.velocity - INTENSITY_VELOCITY[hc])
                n_exec += pl != hc
            if p is not None and i in rp:
                trial.append(replay[rp[i]].velocity - p.velocity)
            n_heard_wrong += hc != level
            ok_heard += hc == level
            ok_played += pl == level
            rows.append((n.pitch, n.velocity, level, h.velocity if h else np.nan, hc, pl))
        x, y = 20 * np.log10(sv), 20 * np.log10(hv)
        slope, intercept = np.polyfit(x, y, 1)
        den = len(score) + len(heard) - len(hp)
        line = (f"seed {d['seed']} {extra or d.get('set', 'dev')}: {len(score)} notes; heard {ok_heard / den:.3f}, "
                f"{n_heard_wrong} heard in the wrong class; heard v (dB) = {slope:.3f} x score + "
                f"{intercept:.2f} (residual {np.std(y - intercept - slope * x):.2f} dB)")
        if not extra:
            line += (f"; played {ok_played / len(score):.3f}, {n_exec} off the planned class, played - planned "
                     f"{np.mean(execution):+.1f} +- {np.std(execution):.1f}; replay - first sd "
                     f"{np.std(trial):.1f} velocity steps")
        print(line)
    tables = [("score level -> heard class", heard_t)]
    if not extra:
        tables += [("planned (heard) class -> played level", exec_t), ("score level -> played level", total_t)]
    for title, table in tables:
        print(f"\n{title}\n      " + " ".join(f"{n:>5}" for n in NAMES))
        for k in range(4):
            print(f"{NAMES[k]:>5} " + " ".join(f"{v:5d}" for v in table[k]))
    r = np.array(rows, float)
    print("\nper key: pitch, notes, heard in the wrong class, played off the heard class")
    for pitch in sorted(set(r[:, 0])):
        m = r[:, 0] == pitch
        print(int(pitch), int(m.sum()), int((r[m, 4] != r[m, 2]).sum()),
              int(((r[m, 5] != r[m, 4]) & (r[m, 5] >= 0)).sum()))
    edges = np.array(VELOCITY_BIN_EDGES, float)
    near = np.min(np.abs(20 * np.log10(r[:, 1][:, None] / edges[None])), axis=1) < 1.0
    wrong = r[:, 4] != r[:, 2]
    print(f"\nheard in the wrong class: {int(wrong.sum())} of {len(r)}; of them within 1 dB of a bin "
          f"edge: {int((wrong & near).sum())}; notes within 1 dB of an edge: {int(near.sum())}")


if __name__ == "__main__":
    main()
