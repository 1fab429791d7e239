"""The evaluator (V): the paper's measures, plus what only the simulation can know.

The learner's report holds every pluck record (what the robot itself perceived) and its models;
the ground truth holds the true string geometry and, per take, the strings that really sounded
and the largest contact force. The true valid set of each focus string and direction is estimated
here by simulating a grid of plucks in a fresh world (the learner never sees it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping, Optional

import numpy as np

from musician.interfaces import EvaluationInputs, Evaluator
from musician.types import GroundTruth, MetricSpec

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.curves import truth_points
from musician_guzheng_pr2.geometry import point_line_distance, ransac_line
from musician_guzheng_pr2.learner import SOUND_LATENCY_S
from musician_guzheng_pr2.validation import BLOCKED

NEXT_ONSETS = 30
"""Fig. 6: the expectation is estimated from the next 30 validated onsets."""
GEOMETRY_MIN_NEXT = 5
"""Fig. 6 on the paper's onsets (``projection_curves(..., geometry_only=True)``): a point whose
expectation would rest on fewer than this many later geometry onsets is left undefined (near the
end of a string's exploration few follow; an assumption, not tuned)."""
AUDIBLE_M = 1e-4
"""A true excitation counts as a sounding note above this deflection."""
VALID_LEVEL = 0.75
"""The model's valid set is Phi^0.75: the actions whose predicted validity is at least this."""


def valid_set_iou(validity: Any, truth: np.ndarray) -> float:
    """IoU of the model's valid set (validity >= ``VALID_LEVEL``) with the true valid set."""
    model = np.asarray(validity) >= VALID_LEVEL
    union = np.sum(model | truth)
    return float(np.sum(model & truth) / union) if union else 1.0


def fig6_figures(curves: Mapping[int, list[float]]) -> tuple[float | None, float | None]:
    """Fig. 6's two figures from per-string projection curves (mm per attempted pluck, NaN where
    undefined): the median over strings of each curve's last defined value (mm), and the median
    over strings of the attempted plucks until the curve is within 1 mm (its length + 1 if
    never); ``None`` where no string has one."""
    finals, to_1mm = [], []
    for curve in curves.values():
        values = [v for v in curve if np.isfinite(v)]
        if values:
            finals.append(values[-1])
        hit = [i + 1 for i, v in enumerate(curve) if np.isfinite(v) and v <= 1.0]
        to_1mm.append(hit[0] if hit else len(curve) + 1)
    return (float(np.median(finals)) if finals else None,
            float(np.median(to_1mm)) if to_1mm else None)


SPECS = {
    "projection_error_mm": MetricSpec("mm", False, "Fig. 6 at the end of geometry exploration: mean "
                                      "distance of the next 30 validated onset projections to each "
                                      "string's RANSAC line (robot frame), median over strings"),
    "plucks_to_1mm": MetricSpec("plucks", False, "median over strings of the attempted plucks on a "
                                "string until its Fig. 6 projection error is within 1 mm"),
    "projection_error_geometry_mm": MetricSpec(
        "mm", False, "projection_error_mm on the paper's onsets: only the geometry exploration's "
        "own validated plucks are fitted and scored (Fig. 6 plots geometry-exploration episodes), "
        "not the AVPE stage's that follow it"),
    "plucks_to_1mm_geometry": MetricSpec("plucks", False, "plucks_to_1mm on the paper's onsets "
                                         "(as projection_error_geometry_mm)"),
    "geometry_error_mm": MetricSpec("mm", False, "mean distance of the frozen string models to the "
                                    "true strings in the world frame (includes the arm's unsensed "
                                    "sag and backlash, which the robot cannot observe)"),
    "iou_at_70": MetricSpec("fraction", True, "IoU of the model's valid set Phi^0.75 with the true "
                            "valid set (valid, and within the safe string force) after 70 AVPE "
                            "plucks (mean over focus strings and directions)"),
    "true_valid_fraction_any_force": MetricSpec("fraction", None, "true_valid_fraction ignoring the "
                                                "force"),
    "iou_final": MetricSpec("fraction", True, "the same IoU after the last AVPE pluck"),
    "iou_at_70_random": MetricSpec("fraction", True, "iou_at_70 of the random-exploration baseline"),
    "iou_final_random": MetricSpec("fraction", True, "iou_final of the random-exploration baseline"),
    "loudness_mae_db_at_50": MetricSpec("dB", False, "mean absolute error of D on held-out valid "
                                        "test plucks after 50 AVPE plucks"),
    "loudness_mae_db": MetricSpec("dB", False, "the same after the last AVPE pluck"),
    "loudness_mae_db_at_50_random": MetricSpec("dB", False, "loudness_mae_db_at_50 of the random "
                                               "baseline"),
    "target_loudness_error_db": MetricSpec("dB", False, "mean absolute difference of achieved and "
                                           "target loudness over targets spanning each explored "
                                           "string's range (valid plucks, Fig. 8 right)"),
    "target_invalid_rate": MetricSpec("fraction", False, "share of the target plucks judged invalid "
                                      "by ear (IV-C; the force is not counted)"),
    "dynamic_range_db_min": MetricSpec("dB", True, "smallest over explored strings of the range "
                                       "(max - min) of measured loudness of valid plucks"),
    "note_accuracy": MetricSpec("fraction", True, "share of plucks in which exactly one string truly "
                                "sounded and one onset was tactile-grounded whose detected note is the "
                                "true one (every pluck record whose take's truth is known: this process's, "
                                "and a resumed run's earlier ones from the run directory's truth.jsonl)"),
    "invalid_rate": MetricSpec("fraction", False, "share of AVPE plucks judged invalid by ear (IV-C; "
                                "the force is not counted)"),
    "safety_violations": MetricSpec("count", False, "takes of the learner's own choices (geometry, "
                                    "exploration, targets, melody) whose largest contact force "
                                    "exceeded the declared maximum safe string force (this process's "
                                    "takes, and a resumed run's earlier pluck records' from "
                                    "truth.jsonl, as in a fresh run; None where the truth of "
                                    "some of them is not known)", 0.0),
    "random_safety_violations": MetricSpec("count", False, "the same count over the takes of "
                                           "uniformly random plucks (Fig. 7's baseline stage and the "
                                           "held-out test plucks), which ignore the force model (None where the "
                                           "truth of some of them is not known: a resume from "
                                           "experience without its truth.jsonl)"),
    "max_contact_force_n": MetricSpec("N", None, "largest contact force of any take of the learner's "
                                      "own choices (None where the truth of some is not known)"),
    "true_valid_fraction": MetricSpec("fraction", None, "share of the evaluation plucks (4-D "
                                      "stratified sample of eta, delta_y, delta_z, rho) that are truly "
                                      "valid: only the intended string released, audibly, and the "
                                      "largest contact force within max_string_force_n (mean over "
                                      "focus strings and directions)"),
    "iou_at_70_trivial": MetricSpec("fraction", True, "best IoU of a trivial predictor (all valid, all "
                                    "invalid, nearest neighbour on AVPE's plucks up to 70) with the "
                                    "true valid set"),
    "iou_at_70_margin": MetricSpec("fraction", True, "iou_at_70 minus iou_at_70_trivial"),
    "invalid_at_70": MetricSpec("count", False, "AVPE plucks judged invalid by ear (IV-C; the force "
                                "is not counted) among the first 70 per focus string and "
                                "direction (Fig. 7)"),
    "invalid_at_70_random": MetricSpec("count", False, "random plucks judged invalid by ear among the "
                                       "first 70 (Fig. 7)"),
    "plucks": MetricSpec("count", None, "pluck attempts in the run (resumed ones included)"),
    "melody_note_accuracy": MetricSpec("fraction", True, "share of the target notes heard in the "
                                       "performance with the right pitch within 0.25 s", 1.0),
    "melody_loudness_error_db": MetricSpec("dB", False, "mean absolute difference between the heard "
                                           "and the planned loudness of the melody's notes"),
    "melody_rehearsal_plucks": MetricSpec("count", None, "plucks played alone before the take to "
                                          "rehearse the melody's notes (melody_rehearsals), with "
                                          "those of its dress rehearsals (melody_dress_rehearsals; "
                                          "not in plucks)"),
}


TakeIndex = Callable[[Mapping[str, Any]], Optional[int]]
"""A pluck record's index into the run directory's takes (None: its truth is not known)."""


def run_takes(inputs: EvaluationInputs, report: Mapping[str, Any]) -> tuple[tuple[GroundTruth | None, ...], TakeIndex]:
    """Every take's truth of the run directory (earlier sessions' first, then this process's),
    and a function giving a pluck record's index into it (``None`` where its truth is not known:
    a record of an earlier session without ``run_take``, or whose take the truth file lacks).
    A record's ``take`` counts the takes of its own process, ``run_take`` those of the run
    directory (:attr:`musician.world.World.takes_in_run`)."""
    n_earlier = len(inputs.earlier_truth_log)
    full = tuple(inputs.earlier_truth_log) + tuple(inputs.truth_log or (inputs.truth,))
    seeds = tuple(inputs.earlier_world_seeds)
    session_start = int(report.get("session_start", 0))

    def index_of(record: Mapping[str, Any]) -> int | None:
        if record.get("take") is None:
            return None
        if record.get("i", 0) >= session_start:  # this process's record
            k = n_earlier + int(record["take"])
        elif record.get("run_take") is not None and int(record["run_take"]) < n_earlier:
            k = int(record["run_take"])  # an earlier session's, whose truth the file kept
            seed = seeds[k] if k < len(seeds) else None
            if record.get("world_seed") is not None and seed is not None \
                    and int(record["world_seed"]) != seed:
                return None  # another run directory's take (experience copied without its truth)
        else:  # an earlier session's whose truth is lost (experience copied without truth.jsonl)
            return None
        return k if 0 <= k < len(full) and full[k] is not None else None

    return full, index_of


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else None


class GuzhengEvaluator(Evaluator):
    """Metrics and the paper's figures for a ``guzheng_pr2`` run."""

    def __init__(self, config: GuzhengConfig, instrument: Any) -> None:
        self.config = config
        self.instrument = instrument
        self._truth_cache: dict[str, Any] = {}

    @property
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        """Every metric, documented."""
        return SPECS

    # -- geometry ----------------------------------------------------------------------------

    def projection_curves(self, report: Mapping[str, Any],
                          geometry_only: bool = False) -> dict[int, list[float]]:
        """Fig. 6: per explored string, the expected projection error (mm) after each attempted
        geometry pluck on it: the mean distance of the next ``NEXT_ONSETS`` validated onset
        projections of its note to the RANSAC line through those so far. ``geometry_only``: only
        the geometry exploration's onsets count, as in the paper's figure (otherwise the AVPE
        stage's, which follow the last geometry pluck, are most of the next ones), and a point
        needs ``GEOMETRY_MIN_NEXT`` of them after it."""
        from musician_guzheng_pr2.strings import measured_strings

        records = report["records"]
        midi = {i: s.midi for i, s in enumerate(measured_strings())}
        curves: dict[int, list[float]] = {}
        for s in report["explored"]:
            note = midi[s]
            proj = [(k, r["projection"]) for k, r in enumerate(records)
                    if r.get("projection") is not None and r.get("note") == note and r["valid"] > 0
                    and (not geometry_only or r["phase"] == "geometry")]
            attempts = [k for k, r in enumerate(records) if r["phase"] == "geometry" and r["string"] == s]
            curve = []
            for k in attempts:
                seen = np.array([p for j, p in proj if j <= k]).reshape(-1, 3)
                nxt = np.array([p for j, p in proj if j > k][:NEXT_ONSETS]).reshape(-1, 3)
                if len(seen) < 2 or len(nxt) < (GEOMETRY_MIN_NEXT if geometry_only else 1):
                    curve.append(float("nan"))
                    continue
                fit = ransac_line(seen, self.config.ransac_threshold_m, np.random.default_rng([s, len(seen)]))
                if fit is None:
                    curve.append(float("nan"))
                    continue
                curve.append(float(np.mean(point_line_distance(nxt, fit[0], fit[1])) * 1000.0))
            curves[s] = curve
        return curves

    def _geometry_metrics(self, report: Mapping[str, Any]) -> dict[str, Any]:
        final, to_1mm = fig6_figures(self.projection_curves(report))
        final_geometry, to_1mm_geometry = fig6_figures(self.projection_curves(report, True))
        truth = {t["key"]: t for t in self.instrument.truth()["strings"]}
        from musician_guzheng_pr2.strings import measured_strings

        keys = [s.key for s in measured_strings()]
        errors = []
        for s, (head, bridge) in report["frozen"].items():
            t = truth[keys[int(s)]]
            th, tb = np.asarray(t["head_m"]), np.asarray(t["bridge_m"])
            u = (tb - th) / np.linalg.norm(tb - th)
            pts = np.asarray(head) + np.linspace(0, 1, 11)[:, None] * (np.asarray(bridge) - np.asarray(head))
            errors.append(float(np.mean(point_line_distance(pts, th, u))) * 1000.0)
        return {"projection_error_mm": final, "plucks_to_1mm": to_1mm,
                "projection_error_geometry_mm": final_geometry,
                "plucks_to_1mm_geometry": to_1mm_geometry,
                "geometry_error_mm": _mean(errors)}

    # -- the true valid set ------------------------------------------------------------------

    def true_valid(self, report: Mapping[str, Any], any_force: bool = False) -> dict[str, np.ndarray]:
        """Per focus ``"s:d"``: the true valid set (bool per grid cell) from simulated plucks:
        exactly one string sounded, the intended one, and the largest contact force stayed within
        ``max_string_force_n`` (a pluck that overloads the string is no valid pluck; the learners'
        V counts it invalid by the same rule, from the sensed force). ``any_force``: the force
        ignored."""
        valid, force = self._truth_grid(report)
        if any_force:
            return valid
        return {k: v & (force[k] <= self.config.max_string_force_n) for k, v in valid.items()}

    def _truth_grid(self, report: Mapping[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Per focus ``"s:d"``: validity ignoring the force (bool) and the largest contact force
        (N) of each grid pluck."""
        key = str(sorted(report.get("fig7", {})))
        if key in self._truth_cache:
            return self._truth_cache[key]
        from musician.truth import TruthLog
        from musician.world import World
        from musician_backends.pybullet_backend import PybulletBackend

        from musician_guzheng_pr2.instrument import GuzhengInstrument
        from musician_guzheng_pr2.robot import KukaPlectrum, PluckCommand

        c = self.config
        instrument, actuator = GuzhengInstrument(c), KukaPlectrum(c)
        truth_log = TruthLog()
        world = World(PybulletBackend(), instrument, actuator, seed=0, timestep_s=c.timestep_s,
                      truth=truth_log)
        out: dict[str, np.ndarray] = {}
        forces: dict[str, np.ndarray] = {}
        try:
            for s_key, (head, bridge) in report["frozen"].items():
                actuator.set_string(int(s_key), np.asarray(head), np.asarray(bridge))
            points = truth_points(c)
            for fkey in report.get("fig7", {}):
                s, d = (int(v) for v in fkey.split(":"))
                midi = instrument.strings[s].midi
                valid, peak = [], []
                for k, (eta, dy, dz, rho) in enumerate(points):
                    cmd = PluckCommand(s, d, float(eta), float(dy), float(dz), float(rho)).array()
                    world.reset(seed=int(np.random.SeedSequence([991, s, d + 1, k]).generate_state(1)[0]))
                    world.perform([(0.0, cmd)], duration_s=actuator.command_duration_s(cmd) + 0.05)
                    # every string the plectrum deflected and released (a touch of the neighbour
                    # counts, even below audibility); valid: only the intended one, audibly
                    released = list(truth_log.last.excitations)
                    valid.append(len(released) == 1 and released[0].element == midi
                                 and released[0].strength >= AUDIBLE_M)
                    peak.append(truth_log.last.max_contact_force_n)
                out[fkey] = np.array(valid, bool)
                forces[fkey] = np.array(peak, float)
        finally:
            world.close()
        self._truth_cache[key] = (out, forces)
        return out, forces

    def _fig7_metrics(self, report: Mapping[str, Any]) -> dict[str, Any]:
        fig7 = report.get("fig7", {})
        if not fig7:
            return {}
        truth = self.true_valid(report)
        truth_any = self.true_valid(report, any_force=True)

        def iou_at(policy: str, n: int | None) -> float | None:
            values = []
            for fkey, entry in fig7.items():
                cps = entry[policy]["checkpoints"]
                idx = len(cps) - 1 if n is None else int(np.searchsorted(cps, min(n, cps[-1])))
                values.append(valid_set_iou(entry[policy]["validity"][idx], truth[fkey]))
            return _mean(values)

        def mae_at(policy: str, n: int | None) -> float | None:
            values = []
            for entry in fig7.values():
                cps = entry[policy]["checkpoints"]
                idx = len(cps) - 1 if n is None else int(np.searchsorted(cps, min(n, cps[-1])))
                pred, y = entry[policy]["loudness"][idx], entry["test_loudness"]
                if pred and y:
                    values.append(float(np.mean(np.abs(np.asarray(pred) - np.asarray(y)))))
            return _mean(values)

        trivial = []
        for fkey, entry in fig7.items():
            t = truth[fkey]
            n_valid = int(t.sum())
            all_valid = n_valid / len(t) if len(t) else None
            all_invalid = 0.0 if n_valid else 1.0
            nn = np.asarray(entry.get("nn_at_70_avpe", []), bool)
            nn_iou = (float(np.sum(nn & t) / max(1, np.sum(nn | t))) if len(nn) == len(t) else 0.0)
            trivial.append(max(all_valid or 0.0, all_invalid, nn_iou))

        def invalid_at(policy: str, n: int) -> float | None:
            values = []
            for entry in fig7.values():
                cps = entry[policy]["checkpoints"]
                values.append(entry[policy]["invalid"][int(np.searchsorted(cps, min(n, cps[-1])))])
            return _mean(values)

        return {"true_valid_fraction": _mean([float(np.mean(t)) for t in truth.values()]),
                "true_valid_fraction_any_force": _mean([float(np.mean(t)) for t in truth_any.values()]),
                "iou_at_70_trivial": _mean(trivial),
                "invalid_at_70": invalid_at("avpe", 70), "invalid_at_70_random": invalid_at("random", 70),
                "iou_at_70": iou_at("avpe", 70), "iou_final": iou_at("avpe", None),
                "iou_at_70_random": iou_at("random", 70), "iou_final_random": iou_at("random", None),
                "loudness_mae_db_at_50": mae_at("avpe", 50), "loudness_mae_db": mae_at("avpe", None),
                "loudness_mae_db_at_50_random": mae_at("random", 50)}

    # -- everything --------------------------------------------------------------------------

    def evaluate(self, inputs: EvaluationInputs) -> dict[str, float | int | bool | None]:
        """All metrics of :attr:`metric_specs` (None where the run has no data for one)."""
        report = inputs.learner_report or {}
        metrics: dict[str, Any] = {k: None for k in SPECS}
        limit = self.config.max_string_force_n  # the experiment's safe force (not the damage limit)
        records_all = report.get("records", [])
        full, index_of = run_takes(inputs, report)
        # each pluck record that played a take, with that take's index (None: its truth is lost)
        played = [(r, index_of(r)) for r in records_all if r.get("take") is not None]
        random_ks = [k for r, k in played if r.get("phase") in ("baseline", "test")]
        random_takes = set(random_ks) - {None}
        n_earlier = len(inputs.earlier_truth_log)
        # the learner's own takes: this session's, and those of earlier sessions' pluck records
        # (their rehearsals and performances were played again in this session)
        recorded = {k for _, k in played} - {None}
        own = [t for k, t in enumerate(full)
               if t is not None and k not in random_takes and (k >= n_earlier or k in recorded)]
        # None where some earlier pluck record's truth is lost (a resume from experience
        # without its truth.jsonl): a count over the rest would read as a fresh run's
        own_known = all(k is not None for r, k in played if r.get("phase") not in ("baseline", "test"))
        metrics["safety_violations"] = (int(sum(1 for t in own if t.max_contact_force_n > limit))
                                        if own_known else None)
        metrics["random_safety_violations"] = (
            int(sum(1 for k in random_takes if full[k].max_contact_force_n > limit))
            if len(random_takes) == len(random_ks) else None)  # None: some takes' truth is lost
        metrics["max_contact_force_n"] = (float(max((t.max_contact_force_n for t in own), default=0.0))
                                          if own_known else None)
        metrics["melody_note_accuracy"], metrics["melody_loudness_error_db"] = self._melody(inputs, report)
        if report.get("planned"):
            metrics["melody_rehearsal_plucks"] = (len(report.get("rehearsal", []))
                                                  + sum(int(d.get("plucks", 0)) for d in report.get("dress", [])))
        records = [r for r in report.get("records", []) if r.get("phase") != "noise"]
        metrics["plucks"] = len(records)
        if not records:
            return metrics
        metrics.update(self._geometry_metrics(report))
        metrics.update(self._fig7_metrics(report))
        if metrics.get("iou_at_70") is not None and metrics.get("iou_at_70_trivial") is not None:
            metrics["iou_at_70_margin"] = metrics["iou_at_70"] - metrics["iou_at_70_trivial"]
        targets = [r for r in records if r["phase"] == "target"]
        good = [abs(r["loudness"] - r["target_db"]) for r in targets if r["valid"] > 0 and r.get("loudness") is not None]
        metrics["target_loudness_error_db"] = _mean(good)
        metrics["target_invalid_rate"] = (sum(1 for r in targets if r["valid"] < 0) / len(targets)) if targets else None
        ranges = []
        for s in report["explored"]:
            loud = [r["loudness"] for r in records if r["string"] == s and r["valid"] > 0 and r.get("loudness") is not None]
            if len(loud) >= 2:
                ranges.append(max(loud) - min(loud))
        metrics["dynamic_range_db_min"] = float(min(ranges)) if ranges else None
        avpe = [r for r in records if r["phase"] in ("avpe", "focus")]
        metrics["invalid_rate"] = (sum(1 for r in avpe if r["valid"] < 0) / len(avpe)) if avpe else None
        metrics["note_accuracy"] = self._note_accuracy(records, full, index_of)
        return metrics

    def _note_accuracy(self, records: list[dict], full: tuple[GroundTruth | None, ...],
                       index_of: TakeIndex) -> float | None:
        hits, total = 0, 0
        for r in records:
            t = index_of(r)
            if t is None or r.get("reason") in ("no tactile pluck", "several tactile plucks", "no onset", BLOCKED):
                continue
            sounded = [e for e in full[t].excitations if e.strength >= AUDIBLE_M]
            if len(sounded) != 1 or r.get("note") is None:
                continue
            total += 1
            hits += int(r["note"] == sounded[0].element)
        return hits / total if total else None

    def _melody(self, inputs: EvaluationInputs, report: Mapping[str, Any]) -> tuple[float | None, float | None]:
        wanted = [n for n in inputs.target.percepts if n.pitch is not None]
        if inputs.score is not None:
            wanted = [n for n in inputs.score if n.pitch is not None]
        heard = list(inputs.performance_percepts)
        if not wanted:
            return None, None
        used: set[int] = set()
        hits = 0
        for n in wanted:
            for j, h in enumerate(heard):
                if j not in used and h.pitch == n.pitch and abs(h.onset_s - n.onset_s) <= 0.25:
                    used.add(j)
                    hits += 1
                    break
        planned = report.get("planned", [])
        errors = []
        for p in planned:
            match = [h for h in heard if h.pitch == p["pitch"] and h.loudness_db is not None
                     and abs(h.onset_s - p["start_s"] - SOUND_LATENCY_S) <= 0.25]
            if match:
                errors.append(abs(match[0].loudness_db - p["target_db"]))
        return hits / len(wanted), _mean(errors)

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        """Fig. 1 right, 4, 6, 7 and 8 of the paper, reproduced."""
        from musician_guzheng_pr2.plots import make_plots

        return make_plots(self, inputs, metrics, Path(plots_dir))
