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


def truth_points(config: Any) -> np.ndarray:
    """The evaluation plucks ``(eta, delta_y m, delta_z m, rho rad)`` per row: the cell centres of
    the ``truth_grid`` over position and deflection (eta-major), each with a waypoint height and
    angle from a fixed-seed Latin hypercube (a stratified sample of the 4-D action space)."""
    from musician_guzheng_pr2.learner import from_unit

    n_eta, n_dy = config.truth_grid
    eta = (np.arange(n_eta) + 0.5) / n_eta
    dy = (np.arange(n_dy) + 0.5) / n_dy
    E, D = np.meshgrid(eta, dy, indexing="ij")
    n = E.size
    rng = np.random.default_rng(4242)
    Z = (rng.permutation(n) + rng.uniform(0, 1, n)) / n
    R = (rng.permutation(n) + rng.uniform(0, 1, n)) / n
    return from_unit(np.column_stack([E.ravel(), D.ravel(), Z, R]), config)


def nearest_neighbour_labels(X_train: np.ndarray, labels: np.ndarray, X_query: np.ndarray) -> np.ndarray:
    """Label (+1 valid) of the nearest training pluck (normalised inputs) for each query: the
    trivial nearest-neighbour predictor of the valid set."""
    from scipy.spatial import cKDTree

    if len(X_train) == 0:
        return np.zeros(len(X_query), bool)
    _, idx = cKDTree(np.asarray(X_train, float)).query(np.asarray(X_query, float))
    return np.asarray(labels, float)[idx] > 0


def fig7_predictions(learner: Any, records: list[dict]) -> dict[str, Any]:
    """Per focus key ``"s:d"``: checkpoints, V on the grid and D on the test set for both
    policies, and the test set's measured loudness."""
    from musician_guzheng_pr2.learner import new_gps, normalise, normalise_record, observe_pluck, validity_label

    c = learner.config
    points = truth_points(c)
    Xg = np.array([normalise(*row, c) for row in points])
    out: dict[str, Any] = {}
    for key in c.focus_strings:
        s = learner.index[key]
        for direction in (1, -1):
            mine = [r for r in records if r.get("string") == s and r.get("direction") == direction]
            safe = c.safety_margin * c.max_string_force_n
            test = [r for r in mine if r["phase"] == "test" and r["valid"] > 0 and r.get("loudness") is not None
                    and (r.get("peak_force_n") or 0.0) < safe]  # the region AVPE may explore
            Xt = np.array([normalise_record(r, c) for r in test]).reshape(-1, 4)
            yt = [float(r["loudness"]) for r in test]
            entry: dict[str, Any] = {"test_loudness": yt, "points": np.round(points, 5).tolist()}
            for policy, phases in (("avpe", ("avpe", "focus")), ("random", ("baseline",))):
                v, d = new_gps(c)
                for r in mine:
                    if r["phase"] == "geometry":
                        observe_pluck(c, v, d, r)
                stage = [r for r in mine if r["phase"] in phases]
                checkpoints, vs, ds, invalid = [], [], [], []
                seen = [r for r in mine if r["phase"] == "geometry"] + stage[:70]
                entry[f"nn_at_70_{policy}"] = nearest_neighbour_labels(
                    np.array([normalise_record(r, c) for r in seen]).reshape(-1, 4),
                    np.array([validity_label(c, r) for r in seen]), Xg).tolist()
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
