"""The paper's figures, reproduced from a run (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician_guzheng_pr2.strings import measured_strings


def make_plots(evaluator: Any, inputs: Any, metrics: Mapping[str, Any], out: Path) -> list[Path]:
    """Write fig1_right, fig4, fig6, fig7, fig8 PNGs into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    report = inputs.learner_report or {}
    records = [r for r in report.get("records", []) if r.get("phase") != "noise"]
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    if not records:
        return paths
    strings = measured_strings()
    cmap = plt.get_cmap("tab20")

    # Fig. 1 right: projected onsets and fitted strings
    fig, ax = plt.subplots(figsize=(7, 6))
    for r in records:
        if r.get("projection") is not None and r.get("note") is not None:
            p = r["projection"]
            ax.scatter(p[0], p[1], s=6, color=cmap((r["note"] - 38) % 20), alpha=0.6)
    for s, (head, bridge) in report.get("frozen", {}).items():
        h, b = np.asarray(head), np.asarray(bridge)
        ax.plot([h[0], b[0]], [h[1], b[1]], color=cmap((strings[int(s)].midi - 38) % 20), lw=1.5)
        ax.annotate(strings[int(s)].key, (h[0], h[1]), fontsize=7)
    ax.set_xlabel("x (m, robot frame)")
    ax.set_ylabel("y (m, robot frame)")
    ax.set_aspect("equal")
    ax.set_title("Projected onsets (dots, colour = heard note) and fitted strings\n"
                 "(ours; paper: Fig. 1 right)")
    paths.append(_save(fig, out / "fig1_right_projected_onsets.png"))

    # Fig. 4: V and D over the action space of the first focus string/direction
    fig7 = report.get("fig7", {})
    if fig7:
        fkey = sorted(fig7)[0]
        s, d = (int(v) for v in fkey.split(":"))
        from musician_guzheng_pr2.learner import AVPE_PHASES, gps_from_records, normalise

        # the learner's final V and D of that string and direction
        v, g = gps_from_records(evaluator.config, records, (s, d), ("geometry",) + AVPE_PHASES)
        e = np.linspace(0, 1, 60)
        dy = np.linspace(evaluator.config.delta_y_min_m, evaluator.config.delta_y_max_m, 50)
        E, Dy = np.meshgrid(e, dy, indexing="ij")
        c = evaluator.config
        X = np.array([normalise(a, b, c.delta_z_m, c.rho_rad, c) for a, b in zip(E.ravel(), Dy.ravel())])
        V = v.validity(X).reshape(E.shape)
        D = g.predict(X)[0].reshape(E.shape)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
        im = axes[0].pcolormesh(E, Dy * 1000, np.ma.masked_where(V < 0.5, D), shading="auto", cmap="viridis")
        axes[0].contour(E, Dy * 1000, V, levels=[0.5, 0.95], colors=["white", "red"])
        fig.colorbar(im, ax=axes[0], label="D: loudness (dBA above noise floor)")
        axes[0].set_title(f"V and D of {strings[s].key} {'in' if d > 0 else 'out'} at delta_z, rho of "
                          f"geometry exploration: contours "
                          "Phi^0.5 (white), Phi^0.95 (red)\n(ours; paper: Fig. 4 left, F#4)", fontsize=9)
        mine = [r for r in records if r["string"] == s and r["direction"] == d]
        ok = [r for r in mine if r["valid"] > 0]
        bad = [r for r in mine if r["valid"] < 0]
        sc = axes[1].scatter([r["eta"] for r in ok], [r["delta_y"] * 1000 for r in ok],
                             c=[r["loudness"] for r in ok], s=10, cmap="viridis")
        axes[1].scatter([r["eta"] for r in bad], [r["delta_y"] * 1000 for r in bad], s=10, color="purple",
                        marker="x", label="invalid")
        fig.colorbar(sc, ax=axes[1], label="loudness (dBA)")
        axes[1].legend(loc="upper right", fontsize=8)
        axes[1].set_title("explored plucks, invalid in purple (ours; paper: Fig. 4 right)", fontsize=9)
        for a in axes:
            a.set_xlabel("string position eta")
            a.set_ylabel("deflection offset delta_y (mm)")
        paths.append(_save(fig, out / "fig4_validity_loudness.png"))

    # Fig. 6: projection error against plucks
    curves = evaluator.projection_curves(report)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for s, curve in curves.items():
        ax.plot(np.arange(1, len(curve) + 1), curve, label=strings[s].key, lw=1)
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 mm (paper: converged ~1 mm)")
    ax.set_yscale("log")
    ax.set_xlabel("attempted plucks on the string")
    ax.set_ylabel("expected projection error (mm)")
    ax.set_title("Projection error of the next 30 onsets to the RANSAC line\n(ours; paper: Fig. 6, "
                 "~1 mm after 10-20 plucks)", fontsize=9)
    ax.legend(fontsize=6, ncol=3)
    paths.append(_save(fig, out / "fig6_projection_error.png"))

    # Fig. 7: IoU and MAE, AVPE against random
    if fig7:
        from musician_guzheng_pr2.evaluator import valid_set_iou

        truth = evaluator.true_valid(report)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
        for fkey, entry in sorted(fig7.items()):
            s, d = (int(v) for v in fkey.split(":"))
            name = f"{strings[s].key} {'in' if d > 0 else 'out'}"
            for policy, style in (("avpe", "-"), ("random", "--")):
                cps = entry[policy]["checkpoints"]
                ious, maes = [], []
                for k in range(len(cps)):
                    ious.append(valid_set_iou(entry[policy]["validity"][k], truth[fkey]))
                    pred = entry[policy]["loudness"][k]
                    maes.append(np.mean(np.abs(np.asarray(pred) - np.asarray(entry["test_loudness"])))
                                if pred else np.nan)
                axes[0].plot(cps, ious, style, label=f"{policy} {name}")
                axes[1].plot(cps, maes, style, label=f"{policy} {name}")
        axes[0].axhline(0.5, color="k", lw=0.6, ls=":")
        axes[0].axvline(70, color="k", lw=0.6, ls=":")
        axes[0].set_title("IoU of Phi^0.75 with the true valid set\n(ours; paper: Fig. 7 left, IoU > 0.5 "
                          "after 70 plucks)", fontsize=9)
        axes[1].axhline(3.0, color="k", lw=0.6, ls=":")
        axes[1].axvline(50, color="k", lw=0.6, ls=":")
        axes[1].set_title("MAE of D on held-out plucks (dB)\n(ours; paper: Fig. 7 right, < 3 dBA within "
                          "50 plucks)", fontsize=9)
        for a in axes:
            a.set_xlabel("plucks")
            a.legend(fontsize=7)
        paths.append(_save(fig, out / "fig7_iou_mae.png"))

    # Fig. 8: loudness per string, target against achieved
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    explored = report.get("explored", [])
    data = [[r["loudness"] for r in records if r["string"] == s and r["valid"] > 0 and r.get("loudness") is not None]
            for s in explored]
    axes[0].boxplot([x if x else [np.nan] for x in data], tick_labels=[strings[s].key for s in explored])
    axes[0].set_ylabel("loudness (dBA above noise floor)")
    axes[0].set_title("Loudness of valid explored plucks per string\n(ours; paper: Fig. 8 left, range "
                      ">= 20 dBA on 13 strings)", fontsize=9)
    axes[0].tick_params(axis="x", labelsize=7)
    targets = [r for r in records if r["phase"] == "target" and r["valid"] > 0]
    axes[1].scatter([r["target_db"] for r in targets], [r["loudness"] for r in targets], s=12)
    if targets:
        lim = [min(r["target_db"] for r in targets) - 3, max(r["target_db"] for r in targets) + 3]
        axes[1].plot(lim, lim, "k--", lw=0.8, label="achieved = target")
        axes[1].fill_between(lim, [lim[0] - 3, lim[1] - 3], [lim[0] + 3, lim[1] + 3], alpha=0.15,
                             label="+-3 dB (paper: usually within 3 dB)")
        axes[1].legend(fontsize=8)
    axes[1].set_xlabel("target loudness (dBA)")
    axes[1].set_ylabel("achieved loudness (dBA)")
    axes[1].set_title("Target against achieved loudness (ours; paper: Fig. 8 right)", fontsize=9)
    paths.append(_save(fig, out / "fig8_loudness.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
