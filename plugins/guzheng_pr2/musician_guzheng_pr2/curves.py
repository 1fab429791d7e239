"""Fig. 7 data: the models of AVPE and of the random baseline after every few plucks.

For each focus string and direction, the validity GP's predictions on the evaluation grid and the
loudness GP's predictions on the held-out test plucks are recorded at checkpoints (0, 5, 10, ...
plucks of that stage). Both policies start from the same geometry-stage data.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CHECK_STEP = 5
"""Plucks between two checkpoints."""


def grid(config: Any) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres ``(eta, delta_y_m)`` of the truth grid, flattened (eta-major)."""
    n_eta, n_dy = config.truth_grid
    eta = (np.arange(n_eta) + 0.5) / n_eta
    dy = config.delta_y_min_m + (np.arange(n_dy) + 0.5) / n_dy * (config.delta_y_max_m - config.delta_y_min_m)
    E, D = np.meshgrid(eta, dy, indexing="ij")
    return E.ravel(), D.ravel()


def fig7_predictions(learner: Any, records: list[dict]) -> dict[str, Any]:
    """Per focus key ``"s:d"``: checkpoints, V on the grid and D on the test set for both
    policies, and the test set's measured loudness."""
    from musician_guzheng_pr2.learner import new_gps, normalise, observe_pluck

    c = learner.config
    g_eta, g_dy = grid(c)
    Xg = np.array([normalise(e, d, c) for e, d in zip(g_eta, g_dy)])
    out: dict[str, Any] = {}
    for key in c.focus_strings:
        s = learner.index[key]
        for direction in (1, -1):
            mine = [r for r in records if r.get("string") == s and r.get("direction") == direction]
            test = [r for r in mine if r["phase"] == "test" and r["valid"] > 0 and r.get("loudness") is not None]
            Xt = np.array([normalise(r["eta"], r["delta_y"], c) for r in test]).reshape(-1, 2)
            yt = [float(r["loudness"]) for r in test]
            entry: dict[str, Any] = {"test_loudness": yt, "grid_eta": g_eta.tolist(),
                                     "grid_delta_y": g_dy.tolist()}
            for policy, phases in (("avpe", ("avpe", "focus")), ("random", ("baseline",))):
                v, d = new_gps(c)
                for r in mine:
                    if r["phase"] == "geometry":
                        observe_pluck(c, v, d, r)
                stage = [r for r in mine if r["phase"] in phases]
                checkpoints, vs, ds, invalid = [], [], [], []
                for n in range(0, len(stage) + 1):
                    if n % CHECK_STEP == 0 or n == len(stage):
                        checkpoints.append(n)
                        vs.append(np.round(v.validity(Xg), 4).tolist())
                        ds.append(np.round(d.predict(Xt)[0], 3).tolist() if len(Xt) else [])
                        invalid.append(sum(1 for r in stage[:n] if r["valid"] < 0))
                    if n < len(stage):
                        observe_pluck(c, v, d, stage[n])
                entry[policy] = {"checkpoints": checkpoints, "validity": vs, "loudness": ds,
                                 "invalid": invalid}
            out[f"{s}:{direction}"] = entry
    return out
