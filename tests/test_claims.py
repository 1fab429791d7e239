"""Claim verdicts on constructed results, and the built-in plugins' claims files."""

from __future__ import annotations

import pytest

from musician.claims import (
    comparison_verdict, judge, parse_claim, plugin_claims_path, read_claims, threshold_verdict,
)
from musician.errors import ConfigError
from musician.registry import PluginRegistry
from musician.stats import paired_difference, summarise, wilcoxon_p


def test_statistics_come_from_scipy_and_handle_small_samples():
    s = summarise([1.0, 2.0, 3.0])
    assert (s.n, s.mean, s.std, s.min, s.max) == (3, 2.0, 1.0, 1.0, 3.0)
    assert s.ci_low == pytest.approx(2.0 - 4.302653 / 3 ** 0.5) and s.ci_high > 4.4
    assert summarise([5.0]).ci_low is None and summarise([2.0, 2.0]).ci_low == 2.0
    assert wilcoxon_p([1, 2, 3, 4, 5]) == pytest.approx(0.0625)  # two-sided minimum for n = 5
    assert wilcoxon_p([1, 2, 3, 4, 5], "greater") == pytest.approx(0.03125)
    assert wilcoxon_p([0.0, 0.0]) is None
    d = paired_difference([3, 4, 5], [1, 1, 1])
    assert d.n == 3 and d.mean_diff == 3.0


def test_threshold_holds_only_when_the_whole_interval_is_on_the_right_side():
    assert threshold_verdict([0.90, 0.91, 0.92, 0.93, 0.94], ">=", 0.5)["status"] == "holds"
    assert threshold_verdict([0.10, 0.11, 0.12, 0.13, 0.14], ">=", 0.5)["status"] == "fails"
    wide = threshold_verdict([0.2, 0.9, 0.4, 0.8, 0.6], ">=", 0.5)
    assert wide["status"] == "inconclusive" and wide["ci_low"] < 0.5 < wide["ci_high"]
    assert threshold_verdict([40.0, 41.0, 42.0], "<=", 60)["status"] == "holds"
    assert threshold_verdict([1.0, 1.0, 1.0], ">=", 1.0)["status"] == "holds"
    assert threshold_verdict([1.0, 1.0, 1.0], ">", 1.0)["status"] == "fails"
    one = threshold_verdict([0.9], ">=", 0.5)
    assert one["status"] == "inconclusive" and one["n"] == 1
    assert threshold_verdict([], ">=", 0.5)["status"] == "inconclusive"
    assert threshold_verdict([0.9, 0.92, 0.91], ">=", 0.5)["ours"].endswith("(n=3)")


def test_comparison_holds_only_when_significant_in_the_claimed_direction():
    better = comparison_verdict([0.9, 0.8, 0.85, 0.95, 0.7], [0.5, 0.6, 0.55, 0.5, 0.6], ">")
    assert better["status"] == "holds" and better["p_value"] == pytest.approx(0.03125)
    worse = comparison_verdict([0.5, 0.6, 0.55, 0.5, 0.6], [0.9, 0.8, 0.85, 0.95, 0.7], ">")
    assert worse["status"] == "fails"
    mixed = comparison_verdict([0.9, 0.5, 0.85, 0.5, 0.7], [0.5, 0.6, 0.55, 0.6, 0.6], ">")
    assert mixed["status"] == "inconclusive"
    less = comparison_verdict([1, 2, 3, 4, 5], [2, 3, 4, 5, 6], "<")
    assert less["status"] == "holds" and less["mean"] == -1.0
    assert comparison_verdict([1, 2], [2, 3], "<")["status"] == "inconclusive"  # p >= 0.25


def test_judge_reads_learners_and_metrics_of_the_runs():
    runs = {"avpe": {s: {"iou": 0.8 + 0.01 * s, "iou_random": 0.7} for s in range(5)},
            "random": {s: {"iou": 0.6} for s in range(4)}}
    learners = ["avpe", "random"]
    vs = parse_claim({"id": "a", "metric": "iou", "test": "avpe > random"}, learners, "t")
    inside = parse_claim({"id": "b", "metric": "iou", "test": "iou > iou_random"}, learners, "t")
    level = parse_claim({"id": "c", "metric": "iou", "test": "iou >= 0.7", "learner": "random"},
                        learners, "t")
    a, b, c = (judge(x, runs, "avpe") for x in (vs, inside, level))
    assert (a["kind"], a["n"], a["status"]) == ("comparison", 4, "inconclusive")  # 4 pairs: p=0.0625
    assert (b["n"], b["status"]) == (5, "holds")
    assert (c["kind"], c["status"]) == ("threshold", "fails")


def test_a_claim_on_a_metric_no_finished_run_reports_says_so():
    """A misspelt metric reads as "no finished runs (n=0)" though the runs finished; the verdict
    names the metric and what the runs report (still inconclusive: nothing was measured)."""
    runs = {"avpe": {s: {"iou": 0.8, "loudness_db": 3.0} for s in range(3)}}
    typo = parse_claim({"id": "t", "metric": "iuo", "test": "iuo >= 0.5"}, ["avpe"], "t")
    pair = parse_claim({"id": "p", "metric": "iou", "test": "iou > iou_randm"}, ["avpe"], "t")
    for claim, name in ((typo, "'iuo'"), (pair, "'iou_randm'")):
        entry = judge(claim, runs, "avpe")
        assert entry["status"] == "inconclusive" and entry["n"] == 0
        assert entry["ours"] == (f"no finished run reports {name} (3 runs finished; they report "
                                 "iou, loudness_db)")
    assert judge(typo, {}, "avpe")["ours"] == "no finished runs (n=0)"


def test_malformed_claims_are_config_errors():
    for entry, text in (({"id": "x", "metric": "m", "test": "m ~ 3"}, "is not 'A OP B'"),
                        ({"id": "x", "metric": "m", "test": "other >= 3"}, "on its metric"),
                        ({"id": "x", "metric": "m", "test": "a > m2"}, "two learners or two metrics"),
                        ({"id": "x", "metric": "m", "test": "m >= 1", "learner": "z"}, "no learner"),
                        ({"metric": "m", "test": "m >= 1"}, "no 'id'")):
        with pytest.raises(ConfigError, match=text):
            parse_claim(entry, ["a", "b"], "t")


@pytest.mark.parametrize("plugin", ["piano_hand", "guzheng_pr2", "xylophone_psyonic"])
def test_every_built_in_plugin_ships_at_least_three_claims_with_a_baseline(plugin):
    info = PluginRegistry().get(plugin)
    claims = read_claims(plugin_claims_path(info), list(info.learners))
    assert len(claims.claims) >= 3 and claims.seeds >= 5
    assert len(info.learners) >= 2  # the method and at least one honest baseline
    for c in claims.claims:
        assert c.paper_figure and c.where and c.metric
    assert set(claims.learners(list(info.learners), info.default_learner)) <= set(info.learners)


def test_verify_takes_a_seed_count_or_seeds_as_sweep_takes_them():
    from musician.verify import verify_seeds

    assert verify_seeds(None, 5) == [0, 1, 2, 3, 4]  # the claims file's count
    assert verify_seeds("3", 5) == [0, 1, 2]  # a count
    assert verify_seeds("0-4", 5) == [0, 1, 2, 3, 4]  # as `musician sweep --seeds 0-4`
    assert verify_seeds("5-9", 5) == [5, 6, 7, 8, 9]  # fresh seeds, e.g. for a re-check
    assert verify_seeds("0,2,7", 5) == [0, 2, 7]
    for bad, text in (("0", "at least 1"), ("4-1", "runs backwards"), ("five", "like 0-4")):
        with pytest.raises(ConfigError, match=text):
            verify_seeds(bad, 5)
