"""report.html: run, comparison, sweep and verify pages built from constructed directories and a
toy run (escaping, relative or embedded media, the config diff, claims, a failed run's error)."""

from __future__ import annotations

import base64
import csv
import json
import logging
import subprocess
import sys
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
import soundfile as sf

from conftest import toy_source
from musician.report import write_compare_report, write_report, write_run_report, write_sweep_report

EVIL = "<script>alert(1)</script>.wav"


class Page(HTMLParser):
    """The tags, attributes and table cells of a page, as a browser would parse them."""

    def __init__(self, html: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.rows: dict[str, list[list[str]]] = {}
        self._table: list[str] = []
        self._cell: list[str] | None = None
        self.text: list[str] = []
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "table":
            self._table.append(dict(attrs).get("id", ""))
            self.rows.setdefault(self._table[-1], [])
        elif tag == "tr" and self._table:
            self.rows[self._table[-1]].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "table" and self._table:
            self._table.pop()
        elif tag in ("td", "th") and self._cell is not None and self._table:
            self.rows[self._table[-1]][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)

    def sources(self, tag: str) -> list[str]:
        return [attrs["src"] for t, attrs in self.tags if t == tag]

    def column(self, table: str, name: str) -> dict[str, str]:
        """``{first cell: cell under header name}`` of a table."""
        header, *rows = self.rows[table]
        index = header.index(name)
        return {row[0]: row[index] for row in rows}


@dataclass
class Defaults:
    """A config class with defaults, as a plugin registers one."""

    trials: int = 6
    speed_m_s: float = 1.0


class FakePlugin:
    """What the report reads from a PluginInfo: its config class and module."""

    def __init__(self, module: str = "no_such_plugin_module") -> None:
        self.config_class = Defaults
        self.module = module


def make_run(folder: Path, *, status: str = "finished", seed: int = 0, speed: float = 2.5,
             metrics: dict | None = None) -> Path:
    """A run directory as the runner writes it, with a target named like a script tag."""
    (folder / "audio").mkdir(parents=True)
    (folder / "plots").mkdir()
    t = np.arange(44100) / 44100
    sf.write(str(folder / "audio" / "target.wav"), (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 44100, subtype="FLOAT")
    sf.write(str(folder / "audio" / "performance.wav"), (0.2 * np.sin(2 * np.pi * 440 * t[:30000])).astype(np.float32), 44100, subtype="FLOAT")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(2, 1))
    fig.add_subplot().plot([0, 1], [0, 1])
    fig.savefig(folder / "plots" / "curve.png")
    meta = {"plugin": "bell", "seed": seed, "status": status, "target": f"/data/{EVIL}",
            "score": "", "start_time": "2026-01-01T00:00:00+00:00",
            "end_time": "2026-01-01T00:00:05+00:00", "wall_time_s": 5.0,
            "versions": {"musician": "0.1.0"}}
    (folder / "meta.json").write_text(json.dumps(meta))
    (folder / "config.json").write_text(json.dumps({"trials": 6, "speed_m_s": speed}))
    metrics = metrics if metrics is not None else {"accuracy": 0.8125, "error_ms": 12.3456, "<b>odd</b>": 3}
    (folder / "metrics.json").write_text(json.dumps(metrics))
    specs = {"accuracy": {"unit": "fraction", "higher_is_better": True, "description": "hits", "perfect": 1.0},
             "error_ms": {"unit": "ms", "higher_is_better": False, "description": "timing", "perfect": 0.0}}
    (folder / "metric_specs.json").write_text(json.dumps(specs))
    (folder / "notes.json").write_text(json.dumps({
        "target": [{"onset_s": 0.1, "pitch": 69, "duration_s": 0.5}],
        "performance": [{"onset_s": 0.12, "pitch": 69, "duration_s": 0.0}]}))
    (folder / "run.log").write_text("INFO start\nWARNING <img src=x onerror=alert(2)>\n")
    return folder


def test_run_report_escapes_every_string_and_links_its_media_relatively(tmp_path):
    run = make_run(tmp_path / "run")
    artifact = '"><img src=x onerror=alert(3)>'
    (run / "audio" / "target.wav").rename(run / "audio" / f"{artifact}.wav")
    (run / "audio" / "target.wav").symlink_to(run / "audio" / f"{artifact}.wav")
    page_path = write_run_report(run, plugin=FakePlugin())
    html = page_path.read_text()
    page = Page(html)
    assert page_path == run / "report.html"
    assert not any(tag in ("script", "b") or (tag == "img" and "onerror" in attrs)
                   for tag, attrs in page.tags)
    text = "".join(page.text)
    assert f"/data/{EVIL}" in text and "<img src=x onerror=alert(2)>" in text and "<b>odd</b>" in text
    assert artifact in text
    images, audio = page.sources("img"), page.sources("audio")
    assert len(audio) == 3 and len(images) == 5  # three spectrograms, the piano roll, one plot
    for src in images + audio:
        assert not src.startswith(("/", "http", "data:")) and (run / unquote(src)).is_file()
    values = page.column("metrics", "value")
    assert values["accuracy"] == "0.8125" and values["error_ms"] == "12.35"
    assert page.column("metrics", "direction")["error_ms"] == "lower is better"
    assert "paper" not in page.rows["metrics"][0]  # no claims.toml: no claims column
    changed = [row for row in page.rows["config"][1:] if row[2]]
    assert changed == [["speed_m_s", "2.5", "1"]]
    assert 'class="changed"' in html


def test_embed_inlines_every_image_and_sound(tmp_path):
    run = make_run(tmp_path / "run")
    page = Page(write_run_report(run, tmp_path / "mail.html", embed=True).read_text())
    sources = page.sources("img") + page.sources("audio")
    assert len(sources) == 6 and all(s.startswith(("data:image/png;base64,", "data:audio/wav;base64,")) for s in sources)


def test_claims_toml_adds_the_papers_figure_and_this_runs_verdict(tmp_path, monkeypatch):
    package = tmp_path / "site" / "bell_claims_plugin"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "claims.toml").write_text(
        '[[claims]]\nid = "acc"\nmetric = "accuracy"\ntest = "accuracy >= 0.9"\n'
        'paper_figure = "Fig. 3: 0.9 accuracy"\n'
        '[[claims]]\nid = "fast"\nmetric = "error_ms"\ntest = "error_ms <= 20"\npaper_figure = "Table 1"\n'
        '[[claims]]\nid = "cmp"\nmetric = "accuracy"\ntest = "avpe > random"\nkind = "comparison"\n')
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    run = make_run(tmp_path / "run")
    page = Page(write_run_report(run, plugin=FakePlugin("bell_claims_plugin")).read_text())
    verdicts = page.column("metrics", "this run")
    assert verdicts["accuracy"].startswith("misses") and "comparison" in verdicts["accuracy"]
    assert verdicts["error_ms"] == "meets" and verdicts["<b>odd</b>"] == ""
    assert "Fig. 3: 0.9 accuracy" in page.column("metrics", "paper")["accuracy"]


def test_failed_run_shows_its_error(tmp_path):
    run = make_run(tmp_path / "run", status="failed: SimulationError: the <hammer> broke", metrics={})
    (run / "metrics.json").unlink()
    html = write_run_report(run).read_text()
    assert 'id="error"' in html and "the &lt;hammer&gt; broke" in html and "status-failed" in html


def test_compare_puts_runs_in_columns_and_sounds_in_rows(tmp_path):
    a = make_run(tmp_path / "a", seed=0, metrics={"accuracy": 0.5})
    b = make_run(tmp_path / "b", seed=1, speed=1.0, metrics={"accuracy": 0.75})
    page = Page(write_compare_report([a, b], tmp_path / "out" / "cmp.html").read_text())
    assert page.rows["metrics"][1] == ["accuracy", "fraction", "higher is better", "0.5", "0.75"]
    assert [row[0] for row in page.rows["audio"][1:]] == ["target", "performance"]
    assert len(page.sources("audio")) == 4
    assert all(src.startswith("../") for src in page.sources("audio"))
    assert page.rows["config"][1] == ["speed_m_s", "2.5", "1"]


def write_sweep(folder: Path, with_claims: bool) -> Path:
    """A sweep directory in the agreed format: two learners x two seeds, one cell failed."""
    cells = []
    for learner, base in (("avpe", 0.8), ("random", 0.5)):
        for seed in (0, 1):
            cell = f"learner={learner}__target=default__seed={seed}"
            failed = learner == "random" and seed == 1
            make_run(folder / "cells" / cell, seed=seed, metrics={"accuracy": base + 0.1 * seed})
            write_run_report(folder / "cells" / cell)
            cells.append({"cell": cell, "learner": learner, "target": "default", "seed": seed,
                          "status": "failed" if failed else "finished", "wall_time_s": 1.5,
                          "error": "SimulationError: <boom>" if failed else "",
                          "accuracy": "" if failed else base + 0.1 * seed})
    (folder / "sweep.json").write_text(json.dumps({"plugin": "bell", "learners": ["avpe", "random"],
                                                   "seeds": [0, 1], "sets": {}, "targets": ["default"],
                                                   "created": "2026-01-01T00:00:00"}))
    with (folder / "results.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, list(cells[0]))
        writer.writeheader()
        writer.writerows(cells)
    (folder / "summary.csv").write_text(
        "group,learner,target,n,accuracy.mean,accuracy.std,accuracy.ci_low,accuracy.ci_high,accuracy.min,accuracy.max\n"
        "learner=avpe__target=default,avpe,default,2,0.85,0.07,0.2,1.5,0.8,0.9\n"
        "learner=random__target=default,random,default,1,0.5,,,,0.5,0.5\n")
    (folder / "comparisons.csv").write_text(
        "group_a,group_b,learner_a,learner_b,metric,n,mean_diff,ci_low,ci_high,p_value,better\n"
        "learner=avpe__target=default,learner=random__target=default,avpe,random,accuracy,1,0.3,,,,none\n")
    if with_claims:
        (folder / "claims.json").write_text(json.dumps({"plugin": "bell", "claims": [
            {"id": "acc", "paper": "the <robot> is accurate", "paper_figure": "Fig. 3: 0.9",
             "where": "Sec. 4", "metric": "accuracy", "test": "accuracy >= 0.9", "kind": "threshold",
             "ours": "0.85 ± 0.65 (n=2)", "mean": 0.85, "ci_low": 0.2, "ci_high": 1.5, "n": 2,
             "p_value": None, "status": "inconclusive"},
            {"id": "beats", "paper": "avpe beats random", "paper_figure": "Fig. 7", "where": "Sec. 5",
             "metric": "accuracy", "test": "avpe > random", "kind": "comparison", "ours": "+0.3",
             "mean": 0.3, "ci_low": None, "ci_high": None, "n": 1, "p_value": 0.02, "status": "holds"}]}))
    return folder


def test_sweep_report_summarises_with_ci_plots_seeds_and_links_cells(tmp_path):
    sweep = write_sweep(tmp_path / "sweep", with_claims=False)
    page_path = write_sweep_report(sweep)
    page = Page(page_path.read_text())
    assert page_path == sweep / "report.html"
    summary = page.rows["summary"]
    accuracy = summary[0].index(next(h for h in summary[0] if h.startswith("accuracy")))
    assert summary[1][accuracy] == "0.85 ± 0.65" and summary[2][accuracy] == "0.5"
    assert page.rows["comparisons"][1][0] == "accuracy"
    links = [attrs["href"] for tag, attrs in page.tags if tag == "a"]
    assert len(links) == 4 and all((sweep / unquote(h)).is_file() for h in links)
    assert "SimulationError: <boom>" in "".join(page.text)
    plots = page.sources("img")
    assert plots == ["report/accuracy.png"] and (sweep / "report" / "accuracy.png").stat().st_size > 1000
    assert "claims" not in page.rows


def test_verify_report_shows_claims_with_verdicts(tmp_path):
    sweep = write_sweep(tmp_path / "verify", with_claims=True)
    page = Page(write_report([sweep]).read_text())
    verdicts = page.column("claims", "verdict")
    assert verdicts == {"acc": "inconclusive", "beats": "holds"}
    assert "the <robot> is accurate" in "".join(page.text)
    assert page.column("claims", "paper's figure")["acc"] == "Fig. 3: 0.9"


def test_report_command_rebuilds_compares_and_refuses_other_folders(tmp_path):
    a, b = make_run(tmp_path / "a"), make_run(tmp_path / "b")

    def report(*args):
        return subprocess.run([sys.executable, "-m", "musician.cli", "report", *map(str, args)],
                              capture_output=True, text=True, timeout=120)

    assert report(a).returncode == 0 and (a / "report.html").is_file()
    compared = report(a, b, "-o", tmp_path / "cmp.html")
    assert compared.returncode == 0 and (tmp_path / "cmp.html").is_file()
    for bad in (tmp_path / "missing", tmp_path / "a" / "audio"):
        result = report(bad)
        assert result.returncode == 2 and result.stderr.startswith("error: ")
        assert result.stderr.strip().count("\n") == 0 and "Traceback" not in result.stderr


@pytest.fixture
def bell(fake_plugins):
    from musician.registry import PluginRegistry

    return PluginRegistry(fake_plugins("toy-bells", {"bell": "toy_bell_good"}, {"toy_bell_good": toy_source()}))


def test_every_run_writes_its_report_even_a_failed_one(bell, tmp_path, caplog):
    from musician import runner
    from musician.errors import AudioInputError

    caplog.set_level(logging.INFO)
    t = np.arange(2 * 44100) / 44100
    rings = sum(0.3 * np.sin(2 * np.pi * 440 * (t - s)) * np.exp(-3 * (t - s)) * (t >= s) for s in (0.2, 1.0))
    target = tmp_path / "bell.wav"
    sf.write(str(target), rings.astype(np.float32), 44100)
    run_dir, result = runner.run(bell, "bell", [{"trials": 2}], 0, tmp_path / "ok", target_path=target)
    page = Page((run_dir / "report.html").read_text())
    assert page.column("metrics", "value").keys() == result.metrics.keys()
    assert "report written in" in (run_dir / "run.log").read_text()
    notes = json.loads((run_dir / "notes.json").read_text())
    assert len(notes["target"]) == len(result.target.percepts) > 0

    silent = tmp_path / "silent.wav"
    sf.write(str(silent), np.zeros(44100, np.float32), 44100)
    with pytest.raises(AudioInputError):
        runner.run(bell, "bell", [{"trials": 2}], 0, tmp_path / "failed", target_path=silent)
    html = (tmp_path / "failed" / "report.html").read_text()
    assert 'id="error"' in html and "AudioInputError" in html


def test_a_report_that_cannot_be_written_only_warns(bell, tmp_path, monkeypatch, caplog):
    from musician import runner
    import musician.report

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(musician.report, "write_run_report", broken)
    caplog.set_level(logging.WARNING)
    run_dir, result = runner.run(bell, "bell", [{"trials": 2}], 0, tmp_path / "ok")
    assert (run_dir / "metrics.json").is_file() and result.metrics
    assert "report.html could not be written: disk full" in caplog.text


def test_a_sweep_plot_linked_out_of_the_sweep_is_drawn_again_not_inlined(tmp_path, caplog):
    """``plots/<metric>.png`` pointing at a file outside the sweep directory (a received sweep):
    the page draws the metric from results.csv instead of showing or inlining that file."""
    sweep = write_sweep(tmp_path / "sweep", with_claims=False)
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"the secret every page would carry\n" * 4)
    (sweep / "plots").mkdir()
    (sweep / "plots" / "accuracy.png").symlink_to(secret)
    with caplog.at_level("WARNING"):
        page_path = write_sweep_report(sweep, embed=True)
    page = page_path.read_text()
    assert base64.b64encode(secret.read_bytes())[:40].decode() not in page
    assert any("outside the sweep directory" in r.getMessage() for r in caplog.records)
    assert (sweep / "report" / "accuracy.png").stat().st_size > 1000
