"""What a user of the glass harp notices: it hears a melody on three ringing glasses, finds the
glasses along its rail by ear, and replays the melody."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musician import NoteEvent, PluginError, Target
from musician.errors import TargetError
from musician.audio_io import read_audio, read_score
from musician.config import build_config
from musician.progress import SILENT
from musician.interfaces import RunContext
from musician.world import World
from musician_backends import PybulletBackend

from musician_glass_harp.config import GlassHarpConfig
from musician_glass_harp.glasses import GlassRow
from musician_glass_harp.hammer import RailHammer
from musician_glass_harp.hearing import GlassEars
from musician_glass_harp.learner import GlassMaps

DATA = Path(__file__).resolve().parents[1] / "musician_glass_harp" / "data"


def test_hears_every_note_of_the_target_while_others_ring():
    config = GlassHarpConfig()
    score = read_score(DATA / "target.mid")
    heard = GlassEars(config).extract(read_audio(DATA / "target.wav"))
    assert [n.pitch for n in heard] == [n.pitch for n in score]
    assert np.max(np.abs([h.onset_s - n.onset_s for h, n in zip(heard, score)])) < 0.006
    loud = {n.velocity: h.loudness_db for h, n in zip(heard, score)}
    assert loud[120] > loud[40] + 6  # velocity is heard as loudness


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    config = build_config(GlassHarpConfig, {"scan_positions": 13, "babble_strikes": 3})
    world = World(PybulletBackend(), GlassRow(config), RailHammer(config), seed=0)
    ears = GlassEars(config)
    learner = GlassMaps(config, world.instrument, world.actuator, ears)
    context = RunContext(0, np.random.default_rng(0), SILENT, tmp_path_factory.mktemp("work"))
    learner.fit(learner.explore(world, Target(None), context), context)
    yield config, world, learner
    world.close()


def test_finds_each_glass_along_the_rail_by_ear(learned):
    config, _, learner = learned
    slots = {p: g["slot"] for p, g in learner.glasses.items()}
    assert sorted(slots) == sorted(config.glass_notes)
    for i, pitch in enumerate(config.glass_notes):  # glasses under slots 1/6, 1/2, 5/6
        assert abs(slots[pitch] - (2 * i + 1) / 6) < 0.09


def test_replays_a_melody_and_refuses_a_note_it_has_no_glass_for(learned, tmp_path):
    config, world, learner = learned
    melody = [NoteEvent(0.3, 79, 100), NoteEvent(0.8, 72, 60), NoteEvent(1.3, 76, 110)]
    take = world.perform(learner.plan(Target(None, tuple(melody))), reset=True)
    heard = GlassEars(config).extract(take.audio)
    assert [n.pitch for n in heard] == [79, 72, 76]
    assert np.max(np.abs([h.onset_s - n.onset_s for h, n in zip(heard, melody)])) < 0.03
    with pytest.raises(TargetError, match="the glasses it found cannot sound"):
        learner.plan(Target(None, (NoteEvent(0.3, 60, 100),)))
    learner.save(tmp_path)
    (tmp_path / "glass_maps.json").write_text('{"format": "musician-glass-harp/glass-maps", '
                                              '"version": 1, "data": {"glasses": {"72": {}}}}')
    with pytest.raises(PluginError, match="not a consistent glass harp model"):
        GlassMaps(config, None, None, None).load(tmp_path)
