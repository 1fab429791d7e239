"""Reports of damaged directories: an item of a run's plots/ or audio/ that is not a readable file
(a directory named like one, a dangling link, a link loop) is left out with one warning, and a
sweep cell's metric spec that is not an object leaves its unit empty; the page is written."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
import soundfile as sf

from musician.report import write_run_report, write_sweep_report
from musician.report.links import Linker


def make_run(folder: Path) -> Path:
    """A small finished run directory: one target sound, one plot, one metric."""
    (folder / "audio").mkdir(parents=True)
    (folder / "plots").mkdir()
    t = np.arange(4410) / 44100
    sf.write(str(folder / "audio" / "target.wav"),
             (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 44100)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1], [0, 1])
    fig.savefig(folder / "plots" / "curve.png")
    (folder / "meta.json").write_text(json.dumps({"plugin": "", "seed": 0, "status": "finished"}))
    (folder / "metrics.json").write_text(json.dumps({"accuracy": 0.5}))
    (folder / "metric_specs.json").write_text(json.dumps({"accuracy": {"unit": "fraction"}}))
    return folder


def spoil(path: Path, kind: str) -> Path:
    """Put a non-file named ``path`` in place: a directory, a dangling link or a link loop."""
    if kind == "directory":
        path.mkdir()
    elif kind == "dangling":
        path.symlink_to(path.parent / "nowhere" / path.name)
    else:
        path.symlink_to(path.name)
    return path


def sources(html: str) -> list[str]:
    """The ``src`` attributes of a page (images and audio players)."""
    return [part.split('"', 1)[0] for part in html.split(' src="')[1:]]


KINDS = ("directory", "dangling", "loop")


@pytest.mark.parametrize("embed", (False, True))
@pytest.mark.parametrize("folder,name", (("plots", "extra.png"), ("audio", "take.wav")))
@pytest.mark.parametrize("kind", KINDS)
def test_a_non_file_in_plots_or_audio_is_left_out_with_one_warning(tmp_path, caplog, kind,
                                                                   folder, name, embed):
    run = make_run(tmp_path / "run")
    bad = spoil(run / folder / name, kind)
    caplog.set_level(logging.WARNING)
    html = write_run_report(run, embed=embed).read_text()
    warnings = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and bad.name in warnings[0].getMessage()
    assert bad.stem not in html
    srcs = sources(html)
    assert len(srcs) == 3  # the target's player and spectrogram, the plot
    if embed:
        assert all(s.startswith("data:") for s in srcs)
    else:
        assert all((run / unquote(s)).is_file() for s in srcs)


def test_the_report_command_writes_the_page_of_a_damaged_run(tmp_path):
    run = make_run(tmp_path / "run")
    for kind in KINDS:
        spoil(run / "plots" / f"{kind}.png", kind)
        spoil(run / "audio" / f"{kind}.wav", kind)
    result = subprocess.run([sys.executable, "-m", "musician.cli", "report", str(run), "--embed"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (run / "report.html").is_file() and "failed outside" not in result.stderr
    assert result.stderr.count("WARNING") == 2 * len(KINDS)


def test_linker_links_what_it_cannot_embed_or_resolve(tmp_path, caplog):
    folder = spoil(tmp_path / "folder.png", "directory")
    loop = spoil(tmp_path / "loop.png", "loop")
    caplog.set_level(logging.WARNING)
    assert Linker(tmp_path, embed=True).url(folder) == "folder.png"
    assert "folder.png could not be embedded" in caplog.text
    assert Linker(tmp_path).href(loop) == "loop.png"
    assert Linker(tmp_path, embed=True).url(loop) == "loop.png"


def write_sweep(folder: Path, specs: object) -> Path:
    """A one-cell sweep directory whose cell's metric_specs.json holds ``specs``."""
    (folder / "cells" / "c1").mkdir(parents=True)
    (folder / "results.csv").write_text(
        "cell,learner,target,seed,status,wall_time_s,error,m1,m2\nc1,a,,0,finished,1,,0.5,2\n")
    (folder / "summary.csv").write_text("group,n,m1.mean,m2.mean\ng1,1,0.5,2\n")
    (folder / "cells" / "c1" / "metric_specs.json").write_text(json.dumps(specs))
    return folder


@pytest.mark.parametrize("spec", ("seconds", 3, ["ms"], True))
def test_a_sweep_metric_spec_that_is_not_an_object_leaves_its_unit_empty(tmp_path, spec):
    sweep = write_sweep(tmp_path / "sweep", {"m1": spec, "m2": {"unit": "ms"}})
    html = write_sweep_report(sweep).read_text()
    header = html.split("<th>m1", 1)[1].split("</th>", 1)[0]
    assert header == "" and 'ms</span>' in html.split("<th>m2", 1)[1].split("</th>", 1)[0]


def test_the_report_command_writes_a_sweep_page_with_a_damaged_spec(tmp_path):
    sweep = write_sweep(tmp_path / "sweep", {"m1": "seconds"})
    result = subprocess.run([sys.executable, "-m", "musician.cli", "report", str(sweep)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (sweep / "report.html").is_file()
