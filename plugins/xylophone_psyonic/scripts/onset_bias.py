"""How loud each bar sounds for the same impact, with and without sub-sample strike onsets.

One impact at 1.5 / 2.6 / 3.5 m/s on each of the 8 bars, at N onset times drawn uniformly (seed 0)
over one physics step after 0.1 s, rendered by ``audio.render`` without noise: per bar the mean
sampled peak over B6's, for ``subsample_onsets=False`` (zero phase on the nearest whole sample, the
default) and ``True``, and the "true" peak (the impact rendered at 16 x 44.1 kHz). The "Twinkle-bar
excess" is the mean over C6 D6 E6 F6 G6 A6 of bar / B6 - 1 (session 20, plugin README).

Run: ``python plugins/xylophone_psyonic/scripts/onset_bias.py [N=200]`` (about 1 min of CPU)
"""
import sys
import numpy as np
from musician_xylophone_psyonic.audio import BarModes, render
from musician_xylophone_psyonic.config import XylophoneConfig


def main() -> int:
    """Print the table (see the module docstring)."""
    if len(sys.argv) > 2 or (len(sys.argv) == 2 and not sys.argv[1].isdigit()):
        print("error: usage: onset_bias.py [N]", file=sys.stderr)
        return 2
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    cfg = XylophoneConfig()
    modes = BarModes(cfg.bar_notes, cfg.tuning_a4_hz, cfg.mallet_modulus_pa, gain_scale=1.0)
    rng = np.random.default_rng(0)
    onsets = 0.1 + rng.uniform(0, 1 / 600, n)
    B = cfg.strike_note
    twinkle = [84, 86, 88, 89, 91, 93]
    excess = {}
    for speed in (1.5, 2.6, 3.5):
        rows = {}
        for sub in (False, True):
            rows[sub] = {bar: np.mean([np.max(np.abs(render(modes, [(t, bar, speed)], [], 0.2, 44100, 0.0,
                                                                subsample_onsets=sub))) for t in onsets])
                         for bar in cfg.bar_notes}
        true = {bar: np.max(np.abs(render(modes, [(0.1, bar, speed)], [], 0.2, 16 * 44100, 0.0)))
                for bar in cfg.bar_notes}
        print(f"speed {speed} m/s: bar: main bar/B6 | new bar/B6 | true (16x) bar/B6 | main sampled/true | new sampled/true")
        for bar in cfg.bar_notes:
            print(f"  {bar}: {rows[False][bar]/rows[False][B]:.4f} | {rows[True][bar]/rows[True][B]:.4f} | "
                  f"{true[bar]/true[B]:.4f} | {rows[False][bar]/true[bar]:.4f} | {rows[True][bar]/true[bar]:.4f}")
        for sub in (False, True):
            excess.setdefault(sub, []).append(np.mean([rows[sub][b] / rows[sub][B] - 1 for b in twinkle]))
            worst = max(abs(rows[sub][b] / rows[sub][B] - 1) for b in cfg.bar_notes)
            print(f"  {'new' if sub else 'main'}: Twinkle-bar excess {excess[sub][-1]:+.4f}, worst |bar/B6-1| {worst:.4f}")
    print(f"Twinkle-bar excess over the three speeds: main {np.mean(excess[False]):+.4f}, new {np.mean(excess[True]):+.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
