"""The run directory's heard.mid: what the robot perceived in its audio target."""

import numpy as np

from musician.audio_io import read_score, write_audio, write_score
from musician.registry import PluginRegistry
from musician.runner import run
from musician.types import NoteEvent, Score

from conftest import toy_source


def test_an_audio_target_writes_what_was_heard_as_midi(fake_plugins, tmp_path):
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_h"}, {"toy_bell_h": toy_source()})
    from toy_bell_h import Bell, BellConfig

    score = Score((NoteEvent(0.5, 69, 100, 0.3), NoteEvent(1.5, 69, 100, 0.3)))
    target = tmp_path / "target.wav"
    write_audio(target, Bell(BellConfig()).render(score, np.random.default_rng(0)))
    out, result = run(PluginRegistry(eps), "bell", [], seed=1, out_dir=tmp_path / "r",
                      target_path=target)
    heard = read_score(out / "heard.mid")
    assert [n.pitch for n in heard] == [p.pitch for p in result.target.percepts] == [69, 69]
    assert np.allclose(heard.onsets_s, [0.5, 1.5], atol=0.03)


def test_a_score_target_writes_no_heard_midi(fake_plugins, tmp_path):
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_i"}, {"toy_bell_i": toy_source()})
    score_path = tmp_path / "only.mid"
    write_score(score_path, Score((NoteEvent(0.5, 69, 100, 0.3),)))
    out, _ = run(PluginRegistry(eps), "bell", [], seed=1, out_dir=tmp_path / "r",
                 score_path=score_path)
    assert not (out / "heard.mid").exists()
