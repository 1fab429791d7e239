"""Two octaves on a moving hand (issue 14, item 4): the ``keys`` config, black keys of real
geometry, the hand on a rail whose motors keep their speed and acceleration limits, and a
small C3-C5 run end to end."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from musician.cli import main
from musician.config import build_config
from musician.errors import ConfigError
from musician.truth import TruthLog
from musician.world import World

from musician_backends.mujoco_backend import MujocoBackend
from musician_piano_hand import rail
from musician_piano_hand.actuator import N_FINGERS, HandActuator, Press
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.instrument import PianoKeyboard
from musician_piano_hand.keyboard import layout, parse_keys

DATA = Path(__file__).resolve().parents[1] / "plugins/piano_hand/musician_piano_hand/data"


# ---- keys ------------------------------------------------------------------------------------

def test_keys_are_names_or_chromatic_ranges_and_the_default_is_the_papers():
    assert parse_keys(PianoHandConfig().keys) == (48, 50, 52, 53)  # C3 D3 E3 F3
    assert parse_keys("C3-C5") == tuple(range(48, 73))  # 25 keys, chromatic
    assert parse_keys("C#3, Db4 F3") == (49, 53, 61)  # sharps, flats, commas
    assert parse_keys("A3-C4 C3") == (48, 57, 58, 59, 60)
    assert PianoKeyboard(PianoHandConfig(keys="C3-C5")).notes == tuple(range(48, 73))


@pytest.mark.parametrize("text, needle", [
    ("", "keys is empty"), ("  ", "keys is empty"), ("H3", "'H3' is not a note name"),
    ("C3 X", "'X' is not a note name"), ("C5-C3", "range C5-C3 is reversed"),
    ("C3 C3", "names a key twice"), ("C3-C4 G3", "names a key twice"),
    ("C9", "outside a piano's range")])
def test_bad_keys_are_one_clear_config_error(text, needle):
    with pytest.raises(ConfigError) as info:
        build_config(PianoHandConfig, {"keys": text})
    line = info.value.one_line()
    assert needle in line and "\n" not in line and "keys" in line


def test_bad_keys_through_the_cli_are_one_line_and_exit_2():
    result = CliRunner().invoke(main, ["run", "--plugin", "piano_hand", "--set", "keys=C5-C3"])
    assert result.exit_code == 2, result.output
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "error:" in lines[0] and "reversed" in lines[0], result.stderr


# ---- black keys ------------------------------------------------------------------------------

def _boxes(mjcf: str) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """Box geoms (pos, half-sizes) of each key body of a keyboard's MJCF (key frame)."""
    root = ET.fromstring(f"<w>{mjcf}</w>")
    out = {}
    for body in root.iter("body"):
        y = float(body.get("pos").split()[1])
        out[body.get("name")] = [
            (np.array([float(v) for v in g.get("pos").split()]) + [0, y, 0],
             np.array([float(v) for v in g.get("size").split()])) for g in body.iter("geom")]
    return out


def test_black_keys_are_raised_shorter_and_narrower_and_white_tails_make_room():
    config = PianoHandConfig(keys="C3-E3")
    boxes = _boxes(PianoKeyboard(config).model().mjcf["worldbody"])
    (c_front, c_front_size), (c_tail, c_tail_size) = boxes["key_C3"]
    ((cs_pos, cs_size),) = boxes["key_Cs3"]
    top = lambda pos, size: pos[2] + size[2]  # noqa: E731
    assert top(cs_pos, cs_size) == pytest.approx(top(c_front, c_front_size) + 0.0064)  # raised
    assert 2 * cs_size[0] == pytest.approx(0.100) and 2 * c_front_size[0] + 2 * c_tail_size[0] \
        == pytest.approx(0.150)  # shorter: 100 mm against 150 mm
    assert 2 * cs_size[1] == pytest.approx(0.0119, abs=2e-4) and 2 * cs_size[1] < 2 * c_front_size[1]
    # C's tail (behind the black key's front) ends before C#, which starts before D's tail
    (_, _), (d_tail, d_tail_size) = boxes["key_D3"]
    assert c_tail[1] + c_tail_size[1] < cs_pos[1] - cs_size[1] < cs_pos[1] + cs_size[1] \
        < d_tail[1] - d_tail_size[1]
    # the C# lies between C and D and its front ends where the white tails end
    assert c_front[1] < cs_pos[1] < boxes["key_D3"][0][0][1]
    assert cs_pos[0] + cs_size[0] == pytest.approx(c_tail[0] + c_tail_size[0])
    # the paper's four white keys: one whole box each, no rail
    default = _boxes(PianoKeyboard(PianoHandConfig()).model().mjcf["worldbody"])
    assert all(len(v) == 1 for v in default.values()) and len(default) == 4
    assert "rail" not in HandActuator(PianoHandConfig()).model().mjcf["actuator"]
    assert not rail.has_rail(PianoHandConfig())
    assert rail.has_rail(PianoHandConfig(keys="C3-C5")) and rail.has_rail(PianoHandConfig(keys="C3"))
    assert not rail.has_rail(PianoHandConfig(keys="G3 A3 B3 C4"))  # four white keys: no rail


# ---- the rail ----------------------------------------------------------------------------------

def _world(config: PianoHandConfig):
    keyboard, hand, truth = PianoKeyboard(config), HandActuator(config), TruthLog()
    world = World(MujocoBackend(), keyboard, hand, seed=0, timestep_s=config.timestep_s, truth=truth)
    return world, keyboard, hand, truth


def test_every_key_of_two_octaves_sounds_from_its_babbling_position_and_only_it():
    config = PianoHandConfig(keys="C3-C5")
    keys = layout(config).pitches
    world, keyboard, hand, truth = _world(config)
    try:
        expected = []
        for position, pairs in rail.babbling_positions(config):
            world_plan = [(0.0, rail.Move(rail.home(config), position))]
            for finger, key in pairs:
                world_plan.append((0.5 * len(world_plan), Press(finger, 3, 0.9, position, key)))
                expected.append(keys[key])
            world.reset(seed=1)
            world.perform(world_plan, duration_s=0.5 * len(world_plan) + 0.5)
            struck = [s[1] for s in truth.last.extra["strikes"]]
            assert struck == [keys[k] for _, k in pairs], (position, struck)
        assert sorted(expected) == list(keys)  # every key of C3-C5 is some finger's
    finally:
        world.close()


def test_the_rail_keeps_its_speed_and_acceleration_limits():
    config = PianoHandConfig(keys="C3-C5", hardware="ideal")
    a, b = rail.HandPosition(0.0, False), rail.HandPosition(12.5, True)  # C3 white -> A#4 black
    duration = rail.move_s(a, b, config)
    dt = 0.001
    ref = np.array([rail.move_reference(a, b, t, config) for t in np.arange(0, duration + 0.05, dt)])
    v = np.diff(ref, axis=0) / dt
    acc = np.diff(v, axis=0) / dt
    assert np.abs(v).max() <= config.rail_speed_m_s * 1.001
    assert np.abs(acc).max() <= config.rail_accel_m_s2 * 1.05
    assert np.allclose(ref[-1], rail.axes_m(b, config))
    # the carriage follows its reference: measured speed near, never far above, the limit; it
    # ends where it was sent; carrying the hand over the keys strikes none of them
    world, keyboard, hand, truth = _world(config)
    try:
        import mujoco

        backend = world.backend
        model, data = backend.native
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "rail_y")
        world.reset(seed=0)
        speeds = []
        for move in (rail.Move(rail.home(config), a), rail.Move(a, b)):
            for step in range(int((rail.move_s(move.start, move.end, config) + 0.1)
                                  / config.timestep_s)):
                backend.set_controls(hand.controls(move, step * config.timestep_s, backend))
                backend.step()
                keyboard.listen(backend)
                speeds.append(float(data.qvel[model.jnt_dofadr[j]]))
        assert float(data.qpos[model.jnt_qposadr[j]]) == pytest.approx(rail.axes_m(b, config)[0],
                                                                       abs=5e-4)
        assert 0.5 * config.rail_speed_m_s <= max(map(abs, speeds)) <= 1.1 * config.rail_speed_m_s
        assert keyboard.truth()["strikes"] == []
    finally:
        world.close()


def test_planning_moves_ahead_of_the_note_and_lets_go_first():
    config = PianoHandConfig(keys="C3-C5")
    keys = layout(config).pitches
    # C3, D3 (same position), then C5 two octaves up, then C#3 (black row, far down)
    onsets = [1.0, 1.6, 2.4, 3.4]
    index = [keys.index(p) for p in (48, 50, 72, 49)]
    presses = [(t - 0.04, k, 2, t) for t, k in zip(onsets, index)]
    travel = rail.plan_travel(config, presses, keys)
    assert travel.positions[0] == travel.positions[1]  # no move between C3 and D3
    assert len({p for p in travel.positions}) == 3
    assert travel.starts == [p[0] for p in presses]  # enough time: no note is delayed
    for begin, a, b in travel.moves[1:]:
        i = travel.positions.index(b)
        assert begin + rail.move_s(a, b, config) <= travel.starts[i] - rail.SETTLE_S + 1e-9
        assert travel.starts[i - 1] + travel.hold_limits[i - 1] + rail.release_s(config) \
            <= begin + 1e-9  # the previous finger lets go before the hand moves
    # too little time: the note is delayed by what the move needs, not dropped
    quick = [(1.0 - 0.04, index[0], 2, 1.0), (1.15 - 0.04, index[2], 2, 1.15)]
    late = rail.plan_travel(config, quick, keys)
    assert late.starts[1] > quick[1][0]


def _render_short_wide_melody(directory: Path) -> tuple[Path, Path]:
    """The first dev_c3c5 melody (generator seed 3000: 12 notes, C3-C5) rendered as the
    held-out sets are: (flac, mid)."""
    import importlib.util

    import pretty_midi
    import soundfile as sf

    from musician_piano_hand.heldout import LEAD_IN_S, SET_SEEDS, WIDE_BPM, WIDE_KEYS, \
        GeneratedNote, generate_melody

    scripts = DATA.parents[1] / "scripts"
    spec = importlib.util.spec_from_file_location("render_heldout", scripts / "render_heldout.py")
    render = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(render)
    _, notes = generate_melody(SET_SEEDS["dev_c3c5"][0], WIDE_KEYS, bpm_range=WIDE_BPM)
    notes = [GeneratedNote(n.onset_s + LEAD_IN_S, n.pitch, n.velocity, n.duration_s) for n in notes]
    melodies = render._melodies_script()
    samples = melodies.voice(melodies.load_samples({n.pitch for n in notes}))
    sf.write(str(directory / "wide.flac"), render.render(notes, samples), 44100)
    midi = pretty_midi.PrettyMIDI()
    piano = pretty_midi.Instrument(program=0)
    piano.notes = [pretty_midi.Note(n.velocity, n.pitch, n.onset_s, n.onset_s + n.duration_s)
                   for n in notes]
    midi.instruments.append(piano)
    midi.write(str(directory / "wide.mid"))
    return directory / "wide.flac", directory / "wide.mid"


def test_a_small_two_octave_run_hears_and_plays_a_held_out_melody(tmp_path):
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline

    flac, mid = _render_short_wide_melody(tmp_path)
    registry = PluginRegistry()
    config = PianoHandConfig(keys="C3-C5", babbling_s=120.0, cv_folds=2, augment_copies=1,
                             batch_size=32)
    result = run_pipeline(registry, registry.get("piano_hand"), config, seed=1,
                          workdir=tmp_path / "run", target_path=flac, score_path=mid)
    try:
        m = result.metrics  # measured (seed 1): heard notes 1.0, notes 1.0, onsets 3.2 ms
        report = result.learner.report()
        assert report["class_pitch"] == list(range(48, 73))  # one class per key, heard in babbling
        assert m["notes_in_score"] == 12
        assert m["percept_note_accuracy"] >= 0.9
        assert m["note_accuracy"] >= 0.9
        assert m["onset_time_diff_ms"] <= 60.0
        # the level and velocity maps are per physical finger (the hand's four), the note
        # classes per key
        models = result.learner.listener.models
        assert len(models.level_map.intercept) == N_FINGERS
        assert len(models.velocity_map.intercept) == N_FINGERS
        # G asks the velocity map (play_dynamics = "velocity", default) for the finger the
        # rail's plan puts on each note, and pulls it
        asked = []
        real = models.velocity_map

        class Spy:
            def __getattr__(self, name):
                return getattr(real, name)

            def command(self, finger, wanted_db):
                asked.append(finger)
                return real.command(finger, wanted_db)

        models.velocity_map = Spy()
        try:
            sequence = result.learner.plan(result.target)[0][1]
        finally:
            models.velocity_map = real
        notes = result.target.percepts
        assert len(asked) == len(notes) and set(asked) <= set(range(N_FINGERS))
        assert len(set(asked)) > 1  # the melody is not played by one finger
        times = np.arange(len(sequence.values)) * sequence.period_s
        for note, finger in zip(notes, asked):
            near = np.abs(times - note.onset_s) < 0.3
            assert sequence.values[near, finger].max() > 0, (note.onset_s, finger)
    finally:
        result.components.close()
