"""`musician sweep` on Ray and `musician verify`, on the toy bell with three learners.

One sweep (learners bell, late, flaky x seeds 0, 1, two workers) runs once for the module; the
tests read its files and judge claims on it; another sweep is interrupted with SIGINT and resumed.
"""

from __future__ import annotations

import csv
import importlib
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from toy_learners import install_toy_learners

from musician.registry import PluginRegistry
from musician.sweep import SweepSpec, parse_grid_sets, parse_seeds, run_sweep


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The toy installed and importable here (and by Ray's workers, through sys.path)."""
    root = tmp_path_factory.mktemp("site")
    env = install_toy_learners(root)
    sys.path.insert(0, str(root))
    importlib.invalidate_caches()
    yield root, env
    sys.path.remove(str(root))


@pytest.fixture(scope="module")
def swept(toy, tmp_path_factory):
    """The 6-cell sweep, run once with two workers."""
    out = tmp_path_factory.mktemp("sweep") / "sw"
    spec = SweepSpec("bells", ["bell", "late", "flaky"], [0, 1])
    outcome = run_sweep(spec, out, workers=2, registry=PluginRegistry())
    return out, outcome


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_grid_parsing():
    assert parse_seeds("0-3") == [0, 1, 2, 3] and parse_seeds("0,2-3,7") == [0, 2, 3, 7]
    assert parse_grid_sets(["a=1,2", "b=[x,y],[z]"]) == {"a": ["1", "2"], "b": ["[x,y]", "[z]"]}
    cells = SweepSpec("p", ["l1", "l2"], [0, 1], {"a": ["1", "2"]}).cells()
    assert len(cells) == 8 and cells[0].cell_id == "learner=l1__a=1__target=default__seed=0"


def test_sweep_writes_one_row_per_cell_and_compares_learners_on_the_same_seeds(swept):
    out, outcome = swept
    assert outcome.ray_start_s is not None and outcome.count("finished") == 5
    rows = read_csv(out / "results.csv")
    assert list(rows[0])[:7] == ["cell", "learner", "target", "seed", "status", "wall_time_s", "error"]
    assert [(r["learner"], r["seed"], r["status"]) for r in rows] == [
        ("bell", "0", "finished"), ("bell", "1", "finished"), ("late", "0", "finished"),
        ("late", "1", "finished"), ("flaky", "0", "finished"), ("flaky", "1", "failed")]
    late = {r["seed"]: float(r["onset_error_ms"]) for r in rows if r["learner"] == "late"}
    bell = {r["seed"]: float(r["onset_error_ms"]) for r in rows if r["learner"] == "bell"}
    assert late["1"] > late["0"] > bell["0"] + 20  # 30 + 5 * seed ms late (10 ms control steps)
    for r in rows[:5]:
        meta = json.loads((out / "cells" / r["cell"] / "meta.json").read_text())
        assert meta["learner"] == r["learner"] and meta["seed"] == int(r["seed"])
    summary = {r["group"]: r for r in read_csv(out / "summary.csv")}
    assert summary["learner=late__target=default"]["n"] == "2"
    assert summary["learner=flaky__target=default"]["n"] == "1"
    mean = float(summary["learner=late__target=default"]["onset_error_ms.mean"])
    assert mean == pytest.approx((late["0"] + late["1"]) / 2)
    comparisons = read_csv(out / "comparisons.csv")
    pair = [c for c in comparisons if (c["learner_a"], c["learner_b"], c["metric"])
            == ("bell", "late", "onset_error_ms")]
    assert len(pair) == 1 and pair[0]["n"] == "2"
    expected = sum(bell[s] - late[s] for s in "01") / 2
    assert float(pair[0]["mean_diff"]) == pytest.approx(expected)
    assert float(pair[0]["p_value"]) == pytest.approx(0.5)  # two seeds cannot decide
    assert pair[0]["better"] == "none"
    flaky = [c for c in comparisons if c["learner_b"] == "flaky" and c["metric"] == "onset_error_ms"]
    assert flaky and all(c["n"] == "1" for c in flaky)  # only the seed both finished
    assert (out / "plots" / "onset_error_ms.png").stat().st_size > 1000
    assert json.loads((out / "sweep.json").read_text())["learners"] == ["bell", "late", "flaky"]


def test_a_sweep_cell_gives_the_metrics_of_musician_run_with_its_seed(swept, tmp_path):
    """The same seed gives the same metrics on one worker or many: a cell that ran in a Ray
    worker (two side by side) and ``musician run`` of its learner and seed in this process."""
    from musician.runner import run

    out, _ = swept
    for learner, seed in (("bell", 1), ("late", 0)):
        here, _ = run(PluginRegistry(), "bells", [], seed=seed, out_dir=tmp_path / f"{learner}{seed}",
                      learner=learner)
        cell = out / "cells" / f"learner={learner}__target=default__seed={seed}"
        assert (here / "metrics.json").read_text() == (cell / "metrics.json").read_text()


def test_ray_gives_each_cell_the_cores_its_plugin_asks_for(toy, tmp_path):
    """The toy asks 2 cores for a ``wide`` run and 1 for the others: on the embedded Ray of
    ``--workers 2`` the wide cell's task holds both (``ray.get_assigned_resources``)."""
    out = tmp_path / "sw"
    outcome = run_sweep(SweepSpec("bells", ["wide"], [0]), out, workers=2, registry=PluginRegistry())
    assert outcome.count("finished") == 1
    cell = out / "cells" / "learner=wide__target=default__seed=0"
    assert json.loads((cell / "experience" / "assigned.json").read_text()).get("CPU") == 2.0


def test_a_failing_cell_is_recorded_and_the_others_finish(swept):
    out, _ = swept
    failed = [r for r in read_csv(out / "results.csv") if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["cell"] == "learner=flaky__target=default__seed=1"
    assert failed[0]["error"] == "PluginError: flaky learner fails on seed 1"
    assert failed[0]["onset_error_ms"] == ""


def test_verify_judges_claims_on_the_sweep(swept, tmp_path):
    from musician.verify import verify

    out, _ = swept
    claims = tmp_path / "claims.toml"
    claims.write_text('''
[sweep]
seeds = 2
[[claims]]
id = "bell_on_time"
paper_figure = "bell within 5 ms"
metric = "onset_error_ms"
test = "onset_error_ms <= 5"
[[claims]]
id = "late_by_100"
metric = "onset_error_ms"
test = "onset_error_ms >= 100"
learner = "late"
[[claims]]
id = "bell_before_late"
metric = "onset_error_ms"
test = "bell < late"
''')
    calls = []

    def sweep(spec, directory):
        calls.append(spec.learners)
        return run_sweep(spec, directory, workers=1)

    result = verify("bells", out, sweep, claims_path=claims)
    assert calls == [["bell", "late"]]
    assert result.outcome.ray_start_s is None  # every cell was finished: Ray never started
    status = {e["id"]: e["status"] for e in result.entries}
    assert status == {"bell_on_time": "holds", "late_by_100": "fails",
                      "bell_before_late": "inconclusive"}  # two seeds: p = 0.25 at best
    written = json.loads((out / "claims.json").read_text())
    assert written["plugin"] == "bells" and written["claims"][0]["n"] == 2
    assert set(written["claims"][0]) >= {"id", "paper", "paper_figure", "where", "metric", "test",
                                         "kind", "ours", "mean", "ci_low", "ci_high", "n",
                                         "p_value", "status"}
    page = (out / "report.html").read_text()  # the verify directory's page shows the verdicts
    assert "bell_on_time" in page and "late_by_100" in page and "inconclusive" in page
    assert all((out / "cells" / c / "report.html").is_file() for c in os.listdir(out / "cells"))



def test_a_sweep_into_cells_run_with_other_settings_is_refused_before_anything_changes(swept, tmp_path):
    """The same cells with another ``--config`` (the sweep's base) into the same ``--out``: the
    finished cells were skipped and their results reported as the new settings' (sweep.json
    rewritten to say so); now one line names a cell and what differs, and nothing is written.
    The same sweep again still resumes: its finished cells are skipped, not run."""
    import shutil

    from musician.errors import ConfigError

    out = tmp_path / "sw"
    shutil.copytree(swept[0], out, symlinks=True)
    before = (out / "sweep.json").read_text()
    other = SweepSpec("bells", ["bell", "late"], [0, 1], base={"trials": 5})
    with pytest.raises(ConfigError, match=r"learner=bell__target=default__seed=0.*another config"
                                          r".*\(and 3 more cells\)"):
        run_sweep(other, out, workers=1, registry=PluginRegistry())
    assert (out / "sweep.json").read_text() == before
    again = run_sweep(SweepSpec("bells", ["bell", "late"], [0, 1]), out, workers=1,
                      registry=PluginRegistry())
    assert again.count("skipped") == 4 and again.count("finished") == 0


def test_a_sweep_resuming_cells_made_with_other_code_says_so(swept, tmp_path, caplog):
    """Every run's meta.json records its code's fingerprints (the core's, the plugin's); a sweep
    that resumes finished cells of other code (here: one cell's core fingerprint is another's)
    still skips them (an edit need not change a result) and says, in one warning, how many
    cells and which package."""
    import json
    import logging
    import shutil

    out = tmp_path / "sw"
    shutil.copytree(swept[0], out, symlinks=True)
    cell = out / "cells" / "learner=late__target=default__seed=1"
    meta = json.loads((cell / "meta.json").read_text())
    assert set(meta["code"]) >= {"musician", "toy_bells_learners"}
    assert all(len(sha) == 64 for sha in meta["code"].values())
    meta["code"]["musician"] = "0" * 64
    (cell / "meta.json").write_text(json.dumps(meta))
    with caplog.at_level(logging.WARNING, logger="musician.sweep"):
        again = run_sweep(SweepSpec("bells", ["bell", "late"], [0, 1]), out, workers=1,
                          registry=PluginRegistry())
    assert again.count("skipped") == 4
    warned = [r.getMessage() for r in caplog.records if "other code" in r.getMessage()]
    assert len(warned) == 1 and warned[0].startswith("1 finished cells") and "musician differs" in warned[0]


def test_a_packages_fingerprint_follows_its_files_not_its_bytecode(tmp_path, monkeypatch):
    from musician.provenance import code_differences, package_fingerprint

    package = tmp_path / "fp_pkg"
    (package / "data").mkdir(parents=True)
    (package / "__init__.py").write_text("X = 1\n")
    (package / "data" / "table.json").write_text("[1]")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = package_fingerprint("fp_pkg")
    (package / "__pycache__").mkdir()
    (package / "__pycache__" / "x.pyc").write_bytes(b"junk")
    package_fingerprint.cache_clear()
    assert package_fingerprint("fp_pkg") == first
    (package / "data" / "table.json").write_text("[2]")
    package_fingerprint.cache_clear()
    second = package_fingerprint("fp_pkg")
    assert second != first and package_fingerprint("no_such_package_here") is None
    (package / "data" / "table.json").chmod(0)  # unreadable (but to root): counted, never fatal
    package_fingerprint.cache_clear()
    assert package_fingerprint("fp_pkg") is not None
    (package / "data" / "table.json").chmod(0o644)
    assert code_differences({"fp_pkg": first, "old": "x"}, {"fp_pkg": second, "new": "y"}) == ["fp_pkg"]
    assert code_differences(None, {"fp_pkg": second}) == []


def test_a_finished_cell_of_another_target_file_is_refused_and_a_moved_one_resumes(swept, tmp_path):
    """Cell names keep a target's stem: a finished cell of ``a/take.wav`` is not the cell of
    ``b/take.wav`` (refused while the file it recorded is there), but the same recordings moved
    to another folder resume (the file it recorded is gone)."""
    import shutil

    from musician.errors import ConfigError

    out = tmp_path / "sw"
    (out / "cells").mkdir(parents=True)
    take = tmp_path / "b" / "take.wav"
    take.parent.mkdir()
    shutil.copy(swept[0] / "cells" / "learner=bell__target=default__seed=0" / "audio" / "target.wav", take)
    cell = out / "cells" / "learner=bell__target=take__seed=0"
    shutil.copytree(swept[0] / "cells" / "learner=bell__target=default__seed=0", cell, symlinks=True)
    meta = json.loads((cell / "meta.json").read_text())
    other = tmp_path / "a" / "take.wav"
    other.parent.mkdir()
    shutil.copy(take, other)
    meta["target"] = str(other)
    (cell / "meta.json").write_text(json.dumps(meta))
    spec = SweepSpec("bells", ["bell"], [0], targets=[str(take)])
    with pytest.raises(ConfigError, match=r"target '.*a/take.wav' \(now '.*b/take.wav'\)"):
        run_sweep(spec, out, workers=1, registry=PluginRegistry())
    other.unlink()  # the data moved: the cell is the same recording's
    assert run_sweep(spec, out, workers=1, registry=PluginRegistry()).count("skipped") == 1


def test_cell_names_keep_the_sign_of_a_negative_value():
    ids = {c.cell_id for c in SweepSpec("p", ["l"], [0], {"offset_db": ["-3", "3", "-0.5"]}).cells()}
    assert ids == {"learner=l__offset_db=m3__target=default__seed=0",
                   "learner=l__offset_db=3__target=default__seed=0",
                   "learner=l__offset_db=m0.5__target=default__seed=0"}


def test_a_cell_asks_ray_for_the_cores_its_run_keeps_busy(caplog):
    """The built-in plugins' cells ask for the processes their runs start: a xylophone PPO cell
    for its ``n_envs`` training environments, its scripted baseline for one; a piano cell for
    ``fit_processes``. The embedded Ray gives a cell at most its ``--workers``; a user's cluster
    gives what the cell asks for."""
    from musician.sweep import cell_cpus, fit_largest_node, validate

    registry = PluginRegistry()
    spec = SweepSpec("xylophone_psyonic", ["ppo_authors_amp30", "scripted"], [0], {"n_envs": ["1", "4"]})
    info = validate(spec, registry)
    asked = {(c.learner, dict(c.sets)["n_envs"]): n
             for c, n in zip(spec.cells(), cell_cpus(spec, info, spec.cells(), 2, None).values())}
    assert asked == {("ppo_authors_amp30", "1"): 1.0, ("ppo_authors_amp30", "4"): 2.0,
                     ("scripted", "1"): 1.0, ("scripted", "4"): 1.0}
    on_cluster = cell_cpus(spec, info, spec.cells(), 2, "auto")
    assert sorted(on_cluster.values()) == [1.0, 1.0, 1.0, 4.0]
    nodes = [{"Alive": True, "Resources": {"CPU": 3.0}}, {"Alive": False, "Resources": {"CPU": 8.0}}]
    assert sorted(fit_largest_node(on_cluster, nodes).values()) == [1.0, 1.0, 1.0, 3.0]  # never waits
    with caplog.at_level(logging.WARNING, logger="musician.sweep"):  # no live CPU node: said so
        assert fit_largest_node(on_cluster, nodes[1:]) == on_cluster
    assert "no live node with CPUs" in caplog.text
    piano = SweepSpec("piano_hand", ["play_by_ear"], [0, 1])
    assert set(cell_cpus(piano, validate(piano, registry), piano.cells(), 2, None).values()) == {2.0}


def test_two_cells_that_would_share_a_directory_are_refused(toy, tmp_path):
    """Cell names keep a target's file stem: ``a/take.wav`` and ``b/take.wav`` would be one cell
    (both rows reporting one run's metrics); the sweep is refused before it starts."""
    from musician.errors import ConfigError
    from musician.sweep import validate

    targets = []
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "take.wav").write_bytes(b"")
        targets.append(str(tmp_path / folder / "take.wav"))
    with pytest.raises(ConfigError, match="share one directory.*a/take.wav.*b/take.wav"):
        validate(SweepSpec("bells", ["bell"], [0], targets=targets), PluginRegistry())

def test_sweep_user_errors_are_one_line_before_ray_starts(toy, tmp_path):
    _, env = toy
    for args, text in ((["--learner", "bell,nope"], "no learner named 'nope'"),
                       (["--seeds", "4-1"], "runs backwards"),
                       (["--set", "trials=many"], "'trials' expects an integer")):
        done = subprocess.run([sys.executable, "-m", "musician.cli", "sweep", "--plugin", "bells",
                               *args, "--out", str(tmp_path / "x")], env=env, capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 2 and text in done.stderr and done.stderr.count("\n") == 1


def test_a_sweep_with_a_failed_cell_exits_1_with_one_line_and_keeps_the_others(toy, tmp_path):
    """`musician sweep` whose cell fails: the other cell is finished and written, the exit code is
    1 (a script running sweeps notices), and stderr ends with one line that says so."""
    _, env = toy
    out = tmp_path / "sw"
    done = subprocess.run([sys.executable, "-m", "musician.cli", "sweep", "--plugin", "bells",
                           "--learner", "flaky", "--seeds", "0-1", "--workers", "1", "--out",
                           str(out), "--quiet"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()  # the failed cell's warning, then the verdict
    assert lines[-1].startswith("error: 1 of 2 cells failed"), done.stderr
    assert "flaky learner fails on seed 1" in lines[0] and len(lines) == 2, done.stderr
    rows = {r["seed"]: r["status"] for r in read_csv(out / "results.csv")}
    assert rows == {"0": "finished", "1": "failed"}


def _sigint_as_at_a_terminal() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _signalled_after_the_first_cell(env: dict, out: Path, signum: int) -> tuple[int, str]:
    """`musician sweep` of the toy's slow learner on seeds 0-3 into ``out``, sent ``signum`` once
    its first cell has finished: ``(exit code, stderr)``."""
    command = [sys.executable, "-m", "musician.cli", "sweep", "--plugin", "bells", "--learner",
               "slow", "--seeds", "0-3", "--workers", "1", "--out", str(out), "--quiet"]
    # a suite started in the background by a non-interactive shell inherits SIGINT ignored,
    # which a Python child keeps (no KeyboardInterrupt): give the sweep Ctrl-C as a terminal does
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_sigint_as_at_a_terminal)
    deadline = time.time() + 120
    while not list((out / "cells").glob("*/metrics.json")) and time.time() < deadline:
        time.sleep(0.2)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    return proc.returncode, stderr


def test_a_sweep_killed_half_way_resumes_without_rerunning_finished_cells(toy, tmp_path):
    """Ctrl-C (SIGINT) on `musician sweep` after the first cell: exit 130, finished cells kept,
    the rest marked interrupted; the same sweep again runs only the unfinished cells."""
    out = tmp_path / "sw"
    returncode, stderr = _signalled_after_the_first_cell(toy[1], out, signal.SIGINT)
    assert returncode == 130, stderr
    rows = read_csv(out / "results.csv")
    finished = [r["cell"] for r in rows if r["status"] == "finished"]
    assert 1 <= len(finished) < 4
    assert all(r["status"] == "interrupted" for r in rows if r["cell"] not in finished)
    stamps = {c: (out / "cells" / c / "metrics.json").stat().st_mtime_ns for c in finished}
    outcome = run_sweep(SweepSpec("bells", ["slow"], [0, 1, 2, 3]), out, workers=2)
    assert outcome.count("skipped") == len(finished)
    assert outcome.count("finished") == 4 - len(finished)
    assert {c: (out / "cells" / c / "metrics.json").stat().st_mtime_ns for c in finished} == stamps
    assert [r["status"] for r in read_csv(out / "results.csv")] == ["finished"] * 4


def test_sigterm_stops_a_sweep_as_ctrl_c_does(toy, tmp_path):
    """SIGTERM (``kill``, ``timeout``, a batch scheduler) on `musician sweep`: the one
    ``interrupted`` line as for Ctrl-C (exit 143), the cells' outcomes written, and neither
    Ray's stack dump nor its temporary folder left behind (session 27's fuzzing, finding 5)."""
    import glob

    out = tmp_path / "sw"
    before = set(glob.glob(os.path.join(tempfile.gettempdir(), "musician-ray-*")))
    returncode, stderr = _signalled_after_the_first_cell(toy[1], out, signal.SIGTERM)
    assert returncode == 143, stderr  # 128 + SIGTERM
    assert [line for line in stderr.splitlines() if line.strip()] == [
        "interrupted: what was written so far is kept"], stderr
    statuses = {r["status"] for r in read_csv(out / "results.csv")}
    assert "finished" in statuses and "interrupted" in statuses
    left = set(glob.glob(os.path.join(tempfile.gettempdir(), "musician-ray-*"))) - before
    assert not left, left


def test_a_finished_cell_whose_metrics_cannot_be_read_runs_again(swept, tmp_path, caplog):
    """Resuming a sweep whose finished cell lost its metrics.json (cut short, emptied, not an
    object): the cell runs again, with a warning, instead of a finished row without metrics
    (session 27's fuzzing, finding 6)."""
    import shutil

    out = tmp_path / "sw"
    shutil.copytree(swept[0], out)
    cell = "learner=bell__target=default__seed=1"
    (out / "cells" / cell / "metrics.json").write_text('{"a":', encoding="utf-8")
    with caplog.at_level(logging.WARNING, logger="musician.sweep"):
        outcome = run_sweep(SweepSpec("bells", ["bell", "late", "flaky"], [0, 1]), out, workers=1)
    assert "metrics.json that cannot be read" in caplog.text and cell in caplog.text
    assert outcome.outcomes[cell].status == "finished" and outcome.count("finished") == 1
    row = next(r for r in read_csv(out / "results.csv") if r["cell"] == cell)
    assert row["status"] == "finished"
    assert [k for k, v in row.items() if v == ""] == ["error"]  # its metrics are back


def test_the_embedded_cluster_listens_on_loopback_only():
    """Nothing of the embedded Ray binds to the machine's network address."""
    from musician.sweep import start_ray

    cluster = start_ray(1)  # before this process imports ray (the CLI's order)
    import ray

    try:
        assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
    finally:
        cluster.shutdown()


def test_the_hearings_numba_kernels_are_compiled_and_cached_before_workers_start(tmp_path):
    """``musician sweep`` compiles librosa's numba kernels that the core's hearing runs in the
    driver, before its workers start: each guvectorized kernel's cache is a pair of files (the
    kernel and its ``guf-`` wrapper) that workers compiling at once can mix up, crashing every
    later run (numba issue 10128). In a fresh cache, one call writes every pair pyin and the
    onset detection need, and the core's own Viterbi decoder (``musician.pyin``, session 21)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    subprocess.run([sys.executable, "-c",
                    "from musician.hearing import compile_kernels; compile_kernels()"],
                   env=env, check=True, timeout=600)
    cached = {p.name for p in tmp_path.rglob("*.nbi")}
    for kernel in ("pitch._pi_wrapper", "utils.__peak_pick", "utils._localmax", "utils._localmin"):
        assert any(name.startswith(kernel) for name in cached), kernel
        assert any(name.startswith("guf-" + kernel) for name in cached), kernel
    assert any(name.startswith("pyin._viterbi_kernel") for name in cached)
