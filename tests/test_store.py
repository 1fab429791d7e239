"""The append-only record store of a run's experience: bad lines, torn lines, symlinks."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys

import pytest

from musician.store import RecordStore, StoreError, write_bytes_atomic


def write_lines(path, lines):
    path.write_text("".join(line + "\n" for line in lines))


def test_a_corrupt_middle_line_is_skipped_and_reported_and_later_lines_are_kept(tmp_path, caplog):
    path = tmp_path / "plucks.jsonl"
    lines = [json.dumps({"i": i}) for i in range(6)]
    lines[2] = '{"i": 2, "loud'  # damaged in the middle
    write_lines(path, lines)
    with caplog.at_level(logging.WARNING):
        records, problems = RecordStore(path).load()
    assert [r["i"] for r in records] == [0, 1, 3, 4, 5]
    assert [p.line for p in problems] == [3]
    assert "line 3" in caplog.text and "3 record(s) after it kept" in caplog.text
    # repaired atomically: the good records stay, the bad line is kept aside, appends continue
    assert [json.loads(x)["i"] for x in path.read_text().splitlines()] == [0, 1, 3, 4, 5]
    assert (tmp_path / "plucks.jsonl.skipped").read_text() == '{"i": 2, "loud\n'
    RecordStore(path).append({"i": 6})
    assert [r["i"] for r in RecordStore(path).load()[0]] == [0, 1, 3, 4, 5, 6]


def test_records_refused_by_the_check_and_non_objects_are_bad_lines(tmp_path):
    path = tmp_path / "s.jsonl"
    write_lines(path, ['{"i": 0}', "[1, 2]", '{"j": 1}', '{"i": 3}'])
    store = RecordStore(path, check=lambda r: None if "i" in r else "no 'i'")
    records, problems = store.load(repair=False)
    assert records == [{"i": 0}, {"i": 3}]
    assert [(p.line, p.reason) for p in problems] == [(2, "a JSON list, not an object"), (3, "no 'i'")]
    assert len(path.read_text().splitlines()) == 4  # repair=False leaves the file alone


def test_a_torn_last_line_is_dropped_and_the_next_append_starts_a_new_line(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_text('{"i": 0}\n{"i": 1}\n{"i": 2')
    records, problems = RecordStore(path).load()
    assert records == [{"i": 0}, {"i": 1}] and problems[0].line == 3
    RecordStore(path).append({"i": 2})
    assert path.read_text() == '{"i": 0}\n{"i": 1}\n{"i": 2}\n'


def test_a_complete_last_record_without_its_newline_is_kept(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_text('{"i": 0}\n{"i": 1}')
    records, problems = RecordStore(path).load()
    assert records == [{"i": 0}, {"i": 1}] and problems == []
    assert path.read_text() == '{"i": 0}\n{"i": 1}\n'


def test_guzheng_pluck_database_keeps_the_plucks_after_a_damaged_one(tmp_path, caplog):
    from musician_guzheng_pr2.learner import PluckDatabase

    pluck = {"phase": "geometry", "string": 3, "direction": 1, "eta": 0.5, "delta_y": 0.004,
             "delta_z": 0.0, "rho": 0.6, "valid": 1}
    lines = [json.dumps({"phase": "noise", "i": 0, "noise": {}})]
    lines += [json.dumps({**pluck, "i": i}) for i in range(1, 6)]
    lines[2] = lines[2][:40]  # damaged by hand in the middle
    lines[4] = json.dumps({"phase": "geometry", "i": 4})  # not a pluck record
    write_lines(tmp_path / "plucks.jsonl", lines)
    with caplog.at_level(logging.WARNING):
        db = PluckDatabase(tmp_path / "plucks.jsonl")
    assert [r["i"] for r in db.records] == [0, 1, 3, 5]
    assert "line 3" in caplog.text and "line 5" in caplog.text and "missing string" in caplog.text
    assert db.next_index == 6  # a skipped pluck's index is not given to a new one


def test_a_symlinked_store_is_refused_without_touching_its_target(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("do not truncate me\n")
    before = precious.stat()
    path = tmp_path / "experience" / "plucks.jsonl"
    path.parent.mkdir()
    os.symlink(precious, path)
    store = RecordStore(path)
    with pytest.raises(StoreError, match="symbolic link"):
        store.load()
    with pytest.raises(StoreError, match="symbolic link"):
        store.append({"i": 0})
    with pytest.raises(StoreError, match="symbolic link"):
        store.rewrite([{"i": 0}])
    with pytest.raises(StoreError, match="symbolic link"):
        write_bytes_atomic(path, b"x")
    assert precious.read_text() == "do not truncate me\n"
    assert precious.stat().st_mtime_ns == before.st_mtime_ns
    assert path.is_symlink()


def test_guzheng_run_into_a_symlinked_pluck_database_is_one_line_exit_2(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep\n")
    out = tmp_path / "run"
    (out / "experience").mkdir(parents=True)
    os.symlink(precious, out / "experience" / "plucks.jsonl")
    # the experience of an earlier run with this very config and seed, so the run resumes into it
    import dataclasses, importlib.metadata, json
    from musician.config import to_dict
    from musician.rundir import MANIFEST, Manifest, config_hash
    from musician_guzheng_pr2.config import GuzhengConfig
    manifest = Manifest("guzheng_pr2", importlib.metadata.version("musician"),
                        config_hash(to_dict(GuzhengConfig())), 0, "avpe")
    (out / MANIFEST).write_text(json.dumps(dataclasses.asdict(manifest)))
    done = subprocess.run([sys.executable, "-m", "musician.cli", "run", "--plugin", "guzheng_pr2",
                           "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "symbolic link" in lines[0]
    assert precious.read_text() == "keep\n"
