"""guzheng_pr2's claims: Fig. 6 is judged on the paper's onsets (the geometry stage's own
plucks, as V-A's string reconstruction stage) beside the headline on every onset, which stays."""

from __future__ import annotations

from pathlib import Path

import musician_guzheng_pr2
from musician.claims import judge, read_claims

CLAIMS = Path(musician_guzheng_pr2.__file__).parent / "claims.toml"


def _verdicts(metrics: dict[str, float]) -> dict[str, str]:
    claims = read_claims(CLAIMS, ["avpe", "random"]).claims
    spread = [-0.02, 0.0, 0.01, 0.02, -0.01]
    runs = {"avpe": {s: {k: v + d for k, v in metrics.items()} for s, d in enumerate(spread)}}
    return {c.id: judge(c, runs, "avpe")["status"] for c in claims
            if c.metric in metrics and c.kind == "threshold"}


def test_fig6_on_the_geometry_onsets_is_a_claim_beside_the_unchanged_headline():
    """Runs whose geometry-stage Fig. 6 meets the paper (1.2 mm, 17 plucks) but whose headline
    does not (2.2 mm, 24 plucks): the geometry claims hold and the headline's still fail."""
    status = _verdicts({"projection_error_geometry_mm": 1.2, "plucks_to_1mm_geometry": 17.0,
                        "projection_error_mm": 2.2, "plucks_to_1mm": 24.0})
    assert status["projection_error_geometry"] == "holds"
    assert status["plucks_to_1mm_geometry"] == "holds"
    assert status["projection_error"] == "fails" and status["plucks_to_1mm"] == "fails"
    status = _verdicts({"projection_error_geometry_mm": 1.7, "plucks_to_1mm_geometry": 22.0})
    assert status == {"projection_error_geometry": "fails", "plucks_to_1mm_geometry": "fails"}
