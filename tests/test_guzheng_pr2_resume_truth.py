"""A resumed guzheng run reports the exploration figures a fresh run reports.

The ground truth of every take is kept in the run directory (``truth.jsonl``, musician.truth), so
that the evaluator of a run resumed from its experience judges the earlier session's plucks too:
``note_accuracy``, ``random_safety_violations``, ``safety_violations`` and ``max_contact_force_n``
were None / 0 / this session's only before (session 17's note).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from conftest import run_small_guzheng_e4_g4

EXPLORATION_FIGURES = ("note_accuracy", "random_safety_violations", "safety_violations",
                       "max_contact_force_n", "plucks")


def _run(out: Path) -> dict:
    run_dir, result = run_small_guzheng_e4_g4(out)
    result.components.close()
    return json.loads((run_dir / "metrics.json").read_text())


def test_a_resumed_run_reports_the_fresh_runs_exploration_figures(small_guzheng_e4_g4_run, tmp_path):
    out, fresh = small_guzheng_e4_g4_run.out, small_guzheng_e4_g4_run.metrics  # resumed in place
    plucks = (out / "experience" / "plucks.jsonl").read_text()
    assert fresh["note_accuracy"] is not None and fresh["max_contact_force_n"] > 0.0
    resumed = _run(out)  # the whole experience is there: no new exploration pluck
    assert (out / "experience" / "plucks.jsonl").read_text() == plucks
    for name in EXPLORATION_FIGURES:
        assert resumed[name] == fresh[name], (name, resumed[name], fresh[name])
    # the same experience without its truth (copied by hand): the random plucks' safety count is
    # unknown, not 0
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "truth.jsonl").unlink()
    blind = _run(copy)
    assert blind["random_safety_violations"] is None
    assert blind["note_accuracy"] is None  # no pluck of its own, none with a known truth


def test_the_truth_file_holds_one_line_per_take_and_reloads_them(tmp_path):
    from musician.truth import TruthLog
    from musician.types import Excitation, GroundTruth

    path = tmp_path / "truth.jsonl"
    first = TruthLog(path)
    takes = [GroundTruth((Excitation(0.1, 66, 2e-3, None, {"eta": 0.4}),), 3.5, 1.2, {"x": [1]}),
             GroundTruth((), 0.0, 1.0)]
    for t in takes:
        first.record(t)
    assert first.takes_in_run == 2 and first.earlier == ()
    second = TruthLog(path)
    assert second.takes_in_run == 2 and len(second.takes) == 0
    assert second.earlier[0].excitations == takes[0].excitations
    assert second.earlier[0].max_contact_force_n == 3.5 and second.earlier[0].extra == {}
    second.record(takes[1])
    assert [json.loads(line)["take"] for line in path.read_text().splitlines()] == [0, 1, 2]


def test_a_lost_line_leaves_its_take_unknown_not_the_next_takes_moved(tmp_path):
    from musician.truth import TruthLog
    from musician.types import GroundTruth

    path = tmp_path / "truth.jsonl"
    log = TruthLog(path)
    for force in (1.0, 2.0, 3.0):
        log.record(GroundTruth((), force, 1.0))
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "{not json", lines[2]]) + "\n")
    again = TruthLog(path)
    assert again.takes_in_run == 3
    assert again.earlier[1] is None
    assert [t.max_contact_force_n for t in (again.earlier[0], again.earlier[2])] == [1.0, 3.0]
    # a take recorded after the repair, then reloaded again: no take number is handed out twice
    again.record(GroundTruth((), 4.0, 1.0))
    third = TruthLog(path)
    assert third.takes_in_run == 4
    assert third.earlier[3].max_contact_force_n == 4.0
    third.record(GroundTruth((), 5.0, 1.0))
    assert [json.loads(line)["take"] for line in path.read_text().splitlines()] == [0, 2, 3, 4]


def test_a_damaged_line_with_an_infinite_number_is_skipped_not_fatal(tmp_path):
    from musician.truth import TruthLog
    from musician.types import GroundTruth

    path = tmp_path / "truth.jsonl"
    TruthLog(path).record(GroundTruth((), 1.0, 1.0))
    with path.open("a") as f:
        f.write('{"take": Infinity, "max_contact_force_n": 1.0, "duration_s": 1.0, "excitations": []}\n')
        f.write('{"take": 1, "max_contact_force_n": 1.0, "duration_s": 1.0, '
                '"excitations": [[0.1, Infinity, 1.0, null, {}]]}\n')
    log = TruthLog(path)
    assert log.takes_in_run == 1 and log.earlier[0].max_contact_force_n == 1.0


def test_experience_copied_without_its_truth_and_resumed_twice_judges_no_take_by_anothers_truth(
        small_guzheng_e4_g4_run, tmp_path):
    """The copied records' takes were numbered in another run directory: after two resumes
    into the copy, the second session's truth file holds takes with those numbers, which are
    other takes (their world seeds differ), so the copied records stay unknown."""
    experience = small_guzheng_e4_g4_run.experience  # the fresh run's, as it wrote it
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copytree(experience, copy / "experience")
    records = [json.loads(line) for line in (copy / "experience" / "plucks.jsonl").read_text().splitlines()]
    # drop the last plucks so that the resumes play new ones and write a truth file of their own
    kept = records[: len(records) - 12]
    (copy / "experience" / "plucks.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    _run(copy)
    assert (copy / "truth.jsonl").is_file()
    twice = _run(copy)
    assert twice["random_safety_violations"] is None or all(
        r.get("phase") not in ("baseline", "test") for r in kept)
    assert twice["safety_violations"] is None and twice["max_contact_force_n"] is None


def test_an_earlier_record_matches_its_truth_line_only_where_their_world_seeds_agree():
    from musician.interfaces import EvaluationInputs
    from musician.types import Audio, GroundTruth, Take, Target
    from musician_guzheng_pr2.evaluator import run_takes

    silence = Audio(np.zeros(441, dtype=np.float32), 44100)
    inputs = EvaluationInputs(Target(audio=silence), Take(silence, {}, 100.0, []), GroundTruth((), 0.0, 1.0),
                              None, truth_log=(GroundTruth((), 0.0, 1.0),),
                              earlier_truth_log=(GroundTruth((), 1.0, 1.0), GroundTruth((), 2.0, 1.0)),
                              earlier_world_seeds=(21, 22))
    report = {"session_start": 2}
    _, index_of = run_takes(inputs, report)
    assert [index_of({"i": i, "take": i, "run_take": i, "world_seed": 21 + i}) for i in (0, 1)] == [0, 1]
    # the same numbers from another run directory (experience copied without its truth.jsonl)
    assert [index_of({"i": i, "take": i, "run_take": i, "world_seed": 11 + i}) for i in (0, 1)] == [None, None]
    assert index_of({"i": 2, "take": 0}) == 2  # this session's
