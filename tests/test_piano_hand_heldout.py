"""The held-out melodies (issue 14, item 3): seeded, in the keyboard's range, 60-140 BPM,
continuous dynamics; a development set and a test set that share no melody; the shipped renders
are the generator's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from musician.audio_io import read_audio, read_score

from musician_piano_hand.evaluator import velocity_level
from musician_piano_hand.heldout import SET_SEEDS, generate_melody, melody_set

DATA = Path(__file__).resolve().parents[1] / "plugins/piano_hand/musician_piano_hand/data"
KEYS = (48, 50, 52, 53)


def test_generated_melodies_are_seeded_in_range_and_dynamically_continuous():
    assert generate_melody(7) == generate_melody(7)
    assert generate_melody(7) != generate_melody(8)
    tempos, velocities = [], []
    for seed in range(40):
        bpm, notes = generate_melody(seed)
        tempos.append(bpm)
        velocities += [n.velocity for n in notes]
        assert {n.pitch for n in notes} <= set(KEYS)
        onsets = np.array([n.onset_s for n in notes])
        assert np.all(np.diff(onsets) >= 0.3 - 1e-9)  # andante: the 200 ms percepts fit
    assert min(tempos) >= 60 and max(tempos) <= 140 and np.ptp(tempos) > 50
    counts = np.bincount([velocity_level(v) for v in velocities], minlength=4)
    assert np.all(counts > 0.1 * len(velocities)), counts  # every dynamic level
    assert len(set(velocities)) > 60  # continuous, not four bin centres


def test_the_test_set_is_not_the_development_set():
    assert not set(SET_SEEDS["dev"]) & set(SET_SEEDS["test"])
    dynamics = ("test_s11_dyn", "test_s14_dyn", "test_s15_dyn", "test_s16_dyn", "test_s17_dyn",
                "test_s18_dyn", "test_s19_dyn", "test_s20_dyn", "test_s21_dyn", "test_s22_dyn",
                "test_s23_dyn", "test_s24_dyn")
    for fresh in ("test_s10", "test_s10_c3c5") + dynamics:  # fresh test sets: seeds no split used
        used = [seed for name, seeds in SET_SEEDS.items() if name != fresh for seed in seeds]
        assert not set(SET_SEEDS[fresh]) & set(used), fresh
        assert len(melody_set(fresh)) == (96 if fresh in dynamics else 48)
    for name in dynamics:
        dyn, dev2 = melody_set(name), melody_set("dev2")  # dev2's design, other melodies
        assert {n.pitch for n in dyn} == {n.pitch for n in dev2} == set(KEYS)
        assert [n.pitch for n in dyn] != [n.pitch for n in dev2]
    assert [n.pitch for n in melody_set("test_s14_dyn")] != [n.pitch for n in melody_set("test_s11_dyn")]
    assert [n.pitch for n in melody_set("test_s15_dyn")] != [n.pitch for n in melody_set("test_s14_dyn")]
    assert [n.pitch for n in melody_set("test_s16_dyn")] != [n.pitch for n in melody_set("test_s15_dyn")]
    assert [n.pitch for n in melody_set("test_s17_dyn")] != [n.pitch for n in melody_set("test_s16_dyn")]
    assert [n.pitch for n in melody_set("test_s18_dyn")] != [n.pitch for n in melody_set("test_s17_dyn")]
    assert [n.pitch for n in melody_set("test_s19_dyn")] != [n.pitch for n in melody_set("test_s18_dyn")]
    assert [n.pitch for n in melody_set("test_s20_dyn")] != [n.pitch for n in melody_set("test_s19_dyn")]
    assert [n.pitch for n in melody_set("test_s21_dyn")] != [n.pitch for n in melody_set("test_s20_dyn")]
    assert [n.pitch for n in melody_set("test_s22_dyn")] != [n.pitch for n in melody_set("test_s21_dyn")]
    assert [n.pitch for n in melody_set("test_s23_dyn")] != [n.pitch for n in melody_set("test_s22_dyn")]
    assert [n.pitch for n in melody_set("test_s24_dyn")] != [n.pitch for n in melody_set("test_s23_dyn")]
    for more in ("dev3", "dev4"):  # more development data of dev2's design, seeds no other split uses
        assert not set(SET_SEEDS[more]) & {s for n, seeds in SET_SEEDS.items() if n != more for s in seeds}
        assert len(melody_set(more)) == 96 and {n.pitch for n in melody_set(more)} == set(KEYS)
    wide = melody_set("test_s10_c3c5")  # the same design as the retired test_c3c5
    assert {n.pitch for n in wide} <= set(range(48, 73)) and len({n.pitch for n in wide}) > 12
    assert [n.pitch for n in wide] != [n.pitch for n in melody_set("test_c3c5")]
    dev, test = melody_set("dev"), melody_set("test")
    assert [n.pitch for n in dev] != [n.pitch for n in test]
    with pytest.raises(ValueError):
        melody_set("train")


@pytest.mark.parametrize("name", ["dev", "test", "test_s10", "dev2", "test_c3c5", "test_s10_c3c5"])
def test_shipped_heldout_renders_are_the_generators(name):
    score, audio = read_score(DATA / f"heldout/{name}.mid"), read_audio(DATA / f"heldout/{name}.flac")
    notes = melody_set(name)
    assert [n.pitch for n in score] == [n.pitch for n in notes]
    assert [n.velocity for n in score] == [n.velocity for n in notes]
    assert np.allclose([n.onset_s for n in score], [n.onset_s for n in notes], atol=0.002)
    assert audio.duration_s >= score.end_s


@pytest.mark.parametrize("args", [["--melodies", "test_s11_dyn"], ["--melodies", "test_s14_dyn"],
                                  ["--melodies", "test_s24_dyn"],
                                  ["--heldout", "--melodies", "test_s23_dyn"],
                                  ["--heldout", "--melodies", "test_s22_dyn"],
                                  ["--heldout", "--melodies", "test_s21_dyn"],
                                  ["--heldout", "--melodies", "test_s20_dyn"],
                                  ["--heldout", "--melodies", "test_s19_dyn"],
                                  ["--heldout", "--melodies", "test_s15_dyn"],
                                  ["--heldout", "--melodies", "test_s18_dyn"],
                                  ["--heldout", "--melodies", "test_s17_dyn"],
                                  ["--heldout"],
                                  ["--heldout", "--melodies", "dev2"]])
def test_measure_dynamics_scores_the_held_out_set_only_when_asked(args):
    """The nine dynamics cases render from development melodies for tuning; the held-out set
    needs ``--heldout`` (a one-time scoring), and ``--heldout`` needs the held-out set."""
    script = Path(__file__).resolve().parents[1] / "plugins/piano_hand/scripts/measure_dynamics.py"
    done = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "held" in done.stderr.splitlines()[-1]


def test_one_dynamic_baseline_is_the_best_single_level_over_the_heard_notes():
    """measure_dynamics' "always one dynamic" column: the heard notes (the same matching) all at
    the best single level; a missed or extra note counts against it as in ``compare``."""
    import importlib.util

    from musician.types import NoteEvent

    script = Path(__file__).resolve().parents[1] / "plugins/piano_hand/scripts/measure_dynamics.py"
    spec = importlib.util.spec_from_file_location("measure_dynamics", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    score = [NoteEvent(float(t), 48, float(v), 0.3) for t, v in
             enumerate([20, 30, 60, 110, 115, 120])]  # pp pp p ff ff ff
    heard = [NoteEvent(float(t), 48, 64.0, 0.0) for t in range(5)] + [NoteEvent(9.0, 48, 64.0, 0.0)]
    # 5 matched (pp pp p ff ff), one missed (ff at 5 s), one extra (9 s): ff best, 2 of 7
    assert module.one_dynamic(score, heard) == pytest.approx(2 / 7)
    assert list(module.level_shares(score, heard)) == pytest.approx([2 / 7, 1 / 7, 0.0, 2 / 7])
    assert module.one_dynamic(score, []) == 0.0
