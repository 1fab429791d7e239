"""Fig. 6 on the paper's onsets: ``projection_error_geometry_mm`` fits and scores only the
geometry exploration's own plucks, while ``projection_error_mm`` also scores the AVPE stage's
that follow the last geometry pluck (issue 15; session 19 found that on a default run those are
all of the "next 30")."""

from __future__ import annotations

import numpy as np
import pytest

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.evaluator import GuzhengEvaluator, fig6_figures
from musician_guzheng_pr2.strings import measured_strings


def _record(phase: str, string: int, note: int, point: np.ndarray) -> dict:
    return {"phase": phase, "string": string, "note": note, "valid": 1,
            "projection": [float(v) for v in point]}


def test_the_paper_onsets_leave_out_the_avpe_stage_that_follows_geometry():
    string = 5
    geometry = measured_strings()[string]
    head, bridge = geometry.head_m, geometry.bridge_m
    along = (bridge - head) / np.linalg.norm(bridge - head)
    across = np.cross(along, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    rng = np.random.default_rng(0)
    on_line = [head + t * (bridge - head) + across * rng.normal(0, 2e-4) for t in np.linspace(0.2, 0.8, 12)]
    # the AVPE stage's onsets lie 3 mm to one side of the line (a model that walked)
    off_line = [head + t * (bridge - head) + across * 3e-3 for t in np.linspace(0.2, 0.8, 30)]
    records = ([_record("geometry", string, geometry.midi, p) for p in on_line]
               + [_record("avpe", string, geometry.midi, p) for p in off_line])
    report = {"records": records, "explored": [string], "frozen": {}}
    evaluator = GuzhengEvaluator(GuzhengConfig(), instrument=None)

    everything = evaluator.projection_curves(report)[string]
    paper = evaluator.projection_curves(report, geometry_only=True)[string]
    assert len(everything) == len(paper) == 12  # one value per attempted geometry pluck
    final_all, _ = fig6_figures({string: everything})
    final_paper, to_1mm = fig6_figures({string: paper})
    assert final_all == pytest.approx(3.0, abs=0.3)  # the last geometry pluck: next 30 are AVPE's
    assert final_paper < 0.5  # scored on the geometry plucks after it, on the line
    assert to_1mm <= 3
    assert np.isnan(paper[-5:]).all() and np.isfinite(paper[-6])  # >= 5 later geometry onsets


def test_fig6_figures_of_no_defined_value():
    assert fig6_figures({}) == (None, None)
    assert fig6_figures({1: [float("nan")] * 4}) == (None, 5.0)
