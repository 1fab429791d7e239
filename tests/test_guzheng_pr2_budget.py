"""guzheng_pr2's V-C exploration budget: the paper's 1300 plucks, geometry stage plus AVPE stage
(Fig. 8 is "after 1300 plucks of autonomous exploration"; session 17 made it the default)."""

from __future__ import annotations

import json

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.learner import GuzhengLearner


def _learner(**fields) -> GuzhengLearner:
    from musician.config import build_config
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = build_config(GuzhengConfig, fields)
    return GuzhengLearner(config, None, KukaPlectrum(config), None)


def test_by_default_the_avpe_stage_fills_the_papers_1300_plucks():
    """The default AVPE stage takes 1300 minus the geometry stage's plucks (verify s15's seeds 0
    and 2 had 312 and 430 geometry plucks), none when the geometry stage used them all, and a
    fixed ``avpe_plucks`` still overrides it."""
    learner = _learner()
    assert learner.config.vc_plucks == 1300 and learner.config.avpe_plucks is None
    assert learner.avpe_budget(312) == 988
    assert learner.avpe_budget(430) == 870
    assert learner.avpe_budget(1400) == 0
    assert _learner(avpe_plucks=520).avpe_budget(312) == 520


def test_a_run_explores_vc_plucks_in_all(tmp_path):
    """A tiny run (the check configuration's two strings) with ``vc_plucks = 30``: its geometry
    and AVPE records make 30 plucks together, whatever the geometry stage used (at most 24)."""
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline
    from musician.config import build_config
    from musician_guzheng_pr2.plugin import CHECK_OVERRIDES

    fields = {k: v for k, v in CHECK_OVERRIDES.items() if k != "avpe_plucks"}
    config = build_config(GuzhengConfig, {**fields, "vc_plucks": 30})
    registry = PluginRegistry()
    result = run_pipeline(registry, registry.get("guzheng_pr2"), config, seed=0,
                          workdir=tmp_path / "experience")
    try:
        lines = (tmp_path / "experience" / "plucks.jsonl").read_text().splitlines()
        phases = [json.loads(line)["phase"] for line in lines]
        geometry, avpe = phases.count("geometry"), phases.count("avpe")
        assert 0 < geometry <= 24 and geometry + avpe == 30, (geometry, avpe)
    finally:
        result.components.close()
