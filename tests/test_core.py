"""The core: value types, audio and MIDI files, config validation, plugin registry, runner."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest
import soundfile as sf

from conftest import toy_source
from musician import Audio, AudioInputError, ConfigError, NoteEvent, PluginError, Score
from musician.audio_io import read_audio, read_score, write_audio, write_score
from musician.config import build_config, parse_set_options, read_config_file, valid_keys
from musician.registry import PluginRegistry
from musician.runner import run


# ---- value types and files -------------------------------------------------------------------


def test_audio_is_float32_mono_and_rejects_stereo_arrays():
    audio = Audio(np.zeros(10, dtype=np.float64), 8000)
    assert audio.samples.dtype == np.float32 and audio.duration_s == pytest.approx(10 / 8000)
    with pytest.raises(AudioInputError):
        Audio(np.zeros((10, 2)), 8000)


def test_read_audio_mixes_stereo_and_resamples_with_a_log_line(tmp_path, caplog):
    t = np.arange(22050) / 22050
    tone = 0.5 * np.sin(2 * np.pi * 440 * t)
    path = tmp_path / "stereo.wav"
    sf.write(path, np.stack([tone, tone], axis=1), 22050)
    with caplog.at_level("INFO"):
        audio = read_audio(path, 44100)
    assert audio.sample_rate == 44100 and abs(len(audio.samples) - 44100) <= 2
    assert audio.peak() == pytest.approx(0.5, abs=0.02)
    assert "mixed 2 channels" in caplog.text and "resampled from 22050 Hz" in caplog.text


@pytest.mark.parametrize("content", ["missing", "corrupt", "silent", "empty"])
def test_bad_audio_files_raise_one_clear_error(tmp_path, content):
    path = tmp_path / "x.wav"
    if content == "corrupt":
        path.write_bytes(b"RIFF\x00\x00not a wave file at all")
    elif content == "silent":
        sf.write(path, np.zeros(4410), 44100)
    elif content == "empty":
        sf.write(path, np.zeros(0), 44100)
    with pytest.raises(AudioInputError) as info:
        read_audio(path)
    assert "\n" not in info.value.one_line()


def test_audio_and_score_round_trip(tmp_path):
    audio = Audio(np.linspace(-0.5, 0.5, 1000, dtype=np.float32), 44100)
    write_audio(tmp_path / "a.wav", audio)
    assert np.allclose(read_audio(tmp_path / "a.wav", allow_silent=True).samples, audio.samples, atol=1e-6)
    score = Score((NoteEvent(0.0, 48, 100, 0.5), NoteEvent(0.667, 50, 40, 0.5)))
    write_score(tmp_path / "s.mid", score)
    back = read_score(tmp_path / "s.mid")
    assert back.pitches == [48, 50]
    assert np.allclose(back.onsets_s, [0.0, 0.667], atol=0.01)
    assert [n.velocity for n in back] == [100, 40]
    assert not list(tmp_path.glob(".*")), "atomic writes leave no temporary files"


# ---- config ----------------------------------------------------------------------------------


@dataclass
class Inner:
    learning_rate: float = 0.03


@dataclass
class Outer:
    babbling_s: float = 120.0
    folds: int = 5
    backend_noise: bool = False
    name: str = "m1"
    levels: tuple[float, ...] = (0.25, 0.5)
    ppo: Inner = field(default_factory=Inner)


def test_config_parses_set_values_by_type_and_nested_keys():
    config = build_config(Outer, parse_set_options(["folds=3", "backend_noise=true",
                                                    "ppo.learning_rate=0.001", "levels=0.1,0.2,0.3"]))
    assert config.folds == 3 and config.backend_noise is True
    assert config.ppo.learning_rate == 0.001 and config.levels == (0.1, 0.2, 0.3)
    assert "ppo.learning_rate" in valid_keys(Outer)


def test_config_unknown_key_lists_valid_keys_and_wrong_type_names_key(tmp_path):
    with pytest.raises(ConfigError, match="valid keys: babbling_s, folds"):
        build_config(Outer, {"no_such_key": "1"})
    with pytest.raises(ConfigError, match="'folds' expects an integer"):
        build_config(Outer, {"folds": "three"})
    path = tmp_path / "c.toml"
    path.write_text("folds = 4\n[ppo]\nlearning_rate = 0.5\n")
    assert build_config(Outer, read_config_file(path)).ppo.learning_rate == 0.5
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid"):
        read_config_file(tmp_path / "bad.json")


# ---- registry --------------------------------------------------------------------------------


def test_registry_reports_broken_plugin_and_duplicate_names(fake_plugins):
    fake_plugins("dist-one", {"bell": "toy_bell_a", "crash": "crashes_on_import"},
                 {"toy_bell_a": toy_source(), "crashes_on_import": "raise RuntimeError('no luck')\n"})
    eps = fake_plugins("dist-two", {"bell": "toy_bell_b"}, {"toy_bell_b": toy_source()})
    registry = PluginRegistry(eps)
    crash = registry.load("crash")
    assert crash.status == "broken" and "RuntimeError: no luck" in crash.reason
    bell = registry.load("bell")
    assert bell.status == "broken"
    assert "dist-one" in bell.reason and "dist-two" in bell.reason


def test_registry_loads_components_and_knows_distribution(fake_plugins):
    registry = PluginRegistry(fake_plugins("toy-dist", {"bell": "toy_bell_c"}, {"toy_bell_c": toy_source()}))
    info = registry.get("bell")
    assert info.distribution == "toy-dist" and info.version == "0.1"
    assert set(info.components) == {"instrument", "actuator", "percept_extractor", "learner", "evaluator"}
    assert info.backend_name == "toy_slide" and registry.backend_class("toy_slide").__name__ == "SlideBackend"


def test_registrar_rejects_wrong_component_types(fake_plugins):
    source = ("import musician\n@musician.hookimpl\ndef register_components(registrar):\n"
              "    registrar.instrument(dict)\n")
    registry = PluginRegistry(fake_plugins("bad-dist", {"bad": "bad_types"}, {"bad_types": source}))
    info = registry.load("bad")
    assert info.status == "broken" and "not a subclass of musician.Instrument" in info.reason


def test_cpus_per_run_is_a_positive_number_or_a_function_of_config_and_learner(fake_plugins):
    """A plugin's ``cpus_per_run`` (the cores a sweep gives each of its cells): a number above 0,
    or a function of the resolved config and learner whose answer is checked when asked."""
    head = "import musician\n@musician.hookimpl\ndef register_components(registrar):\n"
    for i, value in enumerate(("0", "float('nan')", "'2'", "True", "float('inf')")):
        source = head + f"    registrar.cpus_per_run({value})\n"
        info = PluginRegistry(fake_plugins(f"cpus-dist{i}", {f"cpus{i}": f"cpus_bad{i}"},
                                           {f"cpus_bad{i}": source})).load(f"cpus{i}")
        assert info.status == "broken" and "cpus_per_run must be a positive number" in info.reason
    source = ("def cores(config, learner):\n    if learner == 'oops':\n        1 / 0\n"
              "    return {'two': 2, 'none': 0}.get(learner, 1)\n"
              + head + "    registrar.cpus_per_run(cores)\n")
    info = PluginRegistry(fake_plugins("cpus-dist-fn", {"cpusfn": "cpus_fn"},
                                       {"cpus_fn": source})).load("cpusfn")
    assert info.cpus_for(None, "two") == 2.0 and info.cpus_for(None, "other") == 1.0
    with pytest.raises(PluginError, match="gave 0 for learner 'none', not a positive number"):
        info.cpus_for(None, "none")
    with pytest.raises(PluginError, match="function failed for learner 'oops': ZeroDivisionError"):
        info.cpus_for(None, "oops")
    # a slip in the function shows when the plugin loads (each learner's config), not in a sweep
    slip = toy_source() + "    registrar.cpus_per_run(lambda config, learner: config.trails)\n"
    info = PluginRegistry(fake_plugins("cpus-dist-slip", {"cpusslip": "cpus_slip"},
                                       {"cpus_slip": slip})).load("cpusslip")
    assert info.status == "broken" and "cpus_per_run function failed" in info.reason
    numpy_count = toy_source() + "    registrar.cpus_per_run(lambda config, learner: __import__('numpy').int64(2))\n"
    info = PluginRegistry(fake_plugins("cpus-dist-np", {"cpusnp": "cpus_np"},
                                       {"cpus_np": numpy_count})).load("cpusnp")
    assert info.status == "ok" and info.cpus_for(None, "default") == 2.0


def test_registrar_refuses_repeated_calls_unknown_backends_and_default_targets_it_cannot_find(
        fake_plugins, tmp_path):
    """Mistakes a plugin author makes in ``register_components`` show in ``musician plugins``
    (the plugin broken, with the reason), not first when the plugin runs somewhere else."""
    take = tmp_path / "take.wav"
    take.write_bytes(b"")
    head = ("import musician\nfrom musician.interfaces import PhysicsBackend\n"
            "class Half(PhysicsBackend):\n    pass\n"
            "@musician.hookimpl\ndef register_components(registrar):\n")
    cases = {
        "registrar.uses_backend('mujoco')\n    registrar.uses_backend('pybullet')":
            "registrar.uses_backend was called twice",
        "registrar.longest_target(5.0)\n    registrar.longest_target(6.0)":
            "registrar.longest_target was called twice",
        "registrar.default_target(audio='data/take.wav')": "is a relative path",
        f"registrar.default_target(audio={str(tmp_path / 'tune.mid')!r})": "is a MIDI file, not audio",
        f"registrar.default_target(score={str(take)!r})": "is an audio file; a score is a MIDI file",
        "registrar.cpus_per_run(0.00001)": "at least 0.01",
        "registrar.backend('half_engine', Half)": "backend Half does not implement",
        "registrar.check_overrides(['trials'])": "check_overrides must be a mapping",
        "registrar.melody_metrics('no')": "melody_metrics takes True or False",
    }
    for i, (calls, reason) in enumerate(cases.items()):
        module = f"reg_slip{i}"
        info = PluginRegistry(fake_plugins(f"slip-dist{i}", {f"slip{i}": module},
                                           {module: head + "    " + calls + "\n"})).load(f"slip{i}")
        assert info.status == "broken" and reason in info.reason, (calls, info.reason)
    # a default target missing from the installation breaks only the runs that would use it
    missing = head + f"    registrar.default_target(audio={str(tmp_path / 'gone.wav')!r})\n"
    info = PluginRegistry(fake_plugins("slip-dist-m", {"slipm": "reg_slip_m"},
                                       {"reg_slip_m": missing})).load("slipm")
    assert info.status == "ok" and info.default_target_audio == tmp_path / "gone.wav"
    source = head + "    registrar.uses_backend('no_such_engine')\n"
    registry = PluginRegistry(fake_plugins("slip-dist-b", {"slipb": "reg_slip_b"}, {"reg_slip_b": source}))
    with pytest.raises(PluginError, match="is broken: no physics backend named 'no_such_engine'"):
        registry.get("slipb")


# ---- runner ----------------------------------------------------------------------------------


def test_run_writes_a_complete_run_directory_and_is_deterministic(fake_plugins, tmp_path):
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_d", "other": "toy_other"},
                       {"toy_bell_d": toy_source(), "toy_other": "raise SystemExit('must not load')\n"})
    target = tmp_path / "target.wav"
    score_path = tmp_path / "target.mid"
    score = Score((NoteEvent(0.5, 69, 100, 0.3), NoteEvent(1.5, 69, 100, 0.3)))
    from toy_bell_d import Bell, BellConfig
    write_audio(target, Bell(BellConfig()).render(score, np.random.default_rng(0)))
    write_score(score_path, score)
    outs = []
    for i in range(2):
        registry = PluginRegistry(eps)
        out, result = run(registry, "bell", [{"trials": "3"}], seed=7, out_dir=tmp_path / f"r{i}",
                          target_path=target, score_path=score_path)
        outs.append(out)
        assert registry.plugins["other"].status == "not loaded", "run loads only the plugin it runs"
    for name in ("config.json", "meta.json", "metrics.json", "run.log", "audio/target.wav",
                 "audio/performance.wav", "metric_specs.json"):
        assert (outs[0] / name).is_file(), name
    meta = json.loads((outs[0] / "meta.json").read_text())
    assert meta["seed"] == 7 and meta["status"] == "finished" and meta["wall_time_s"] > 0
    assert "musician" in meta["versions"] and "toy-dist" in meta["versions"]
    assert set(meta["code"]) == {"musician", "toy_bell_d"}  # the code's fingerprints
    assert meta["code"] == json.loads((outs[1] / "meta.json").read_text())["code"]
    assert json.loads((outs[0] / "config.json").read_text())["trials"] == 3
    metrics = [(o / "metrics.json").read_text() for o in outs]
    assert metrics[0] == metrics[1]
    assert json.loads(metrics[0])["count_ok"] == 1.0
    assert json.loads(metrics[0])["onset_error_ms"] < 15.0
    meta["code"]["toy_bell_d"] = "0" * 64  # as if the plugin had been edited since
    (outs[0] / "meta.json").write_text(json.dumps(meta))
    run(PluginRegistry(eps), "bell", [{"trials": "3"}], seed=7, out_dir=outs[0],
        target_path=target, score_path=score_path)
    log_text = (outs[0] / "run.log").read_text()
    assert "was made with other code (toy_bell_d differs)" in log_text
    assert (outs[0] / "metrics.json").read_text() == metrics[0]



def test_an_unpitched_instrument_turns_the_cores_melody_metrics_off(fake_plugins, tmp_path):
    """The core adds its melody metrics (its transcriber's hearing) to a run of pitched notes;
    ``registrar.melody_metrics(False)`` (a drum) keeps only the plugin's own."""
    source = toy_source() + "    registrar.melody_metrics(False)\n"
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_d", "drum": "toy_drum_u"},
                       {"toy_bell_d": toy_source(), "toy_drum_u": source})
    from musician.runner import resolve_config, run_pipeline

    results = {}
    for name in ("bell", "drum"):
        registry = PluginRegistry(eps)
        info = registry.get(name)
        results[name] = run_pipeline(registry, info, resolve_config(info, {"trials": 2}), 1,
                                     tmp_path / name)
        results[name].components.close()
    pitched, unpitched = results["bell"], results["drum"]
    assert "melody_note_accuracy" in pitched.metrics
    assert not any(k.startswith("melody_") for k in unpitched.metrics)
    assert unpitched.metrics["count_ok"] == pitched.metrics["count_ok"]

def test_meta_records_the_inputs_a_run_used_and_a_rerun_leaves_none_of_the_last_ones_files(
        fake_plugins, tmp_path):
    """A target alone is the run's only input: meta.json (and so the report) does not name the
    plugin's default score beside it. A score-only rerun into the same directory hears no audio:
    the first run's ``heard.mid`` does not stay there as if it had."""
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_m"}, {"toy_bell_m": toy_source()})
    from toy_bell_m import Bell, BellConfig

    score = Score((NoteEvent(0.5, 69, 100, 0.3), NoteEvent(1.5, 69, 100, 0.3)))
    target, score_path = tmp_path / "target.wav", tmp_path / "only.mid"
    write_audio(target, Bell(BellConfig()).render(score, np.random.default_rng(0)))
    write_score(score_path, score)
    out, _ = run(PluginRegistry(eps), "bell", [], seed=1, out_dir=tmp_path / "r", target_path=target)
    meta = json.loads((out / "meta.json").read_text())
    assert (meta["target"], meta["score"]) == (str(target), "")
    assert (out / "heard.mid").is_file()
    run(PluginRegistry(eps), "bell", [], seed=1, out_dir=out, score_path=score_path)
    meta = json.loads((out / "meta.json").read_text())
    assert (meta["target"], meta["score"]) == ("", str(score_path))
    assert not (out / "heard.mid").exists()
    default, _ = run(PluginRegistry(eps), "bell", [], seed=1, out_dir=tmp_path / "d")
    assert json.loads((default / "meta.json").read_text())["score"].endswith(".mid")

def test_a_score_only_target_is_rendered_for_listening(fake_plugins, tmp_path):
    eps = fake_plugins("toy-dist", {"bell": "toy_bell_e"}, {"toy_bell_e": toy_source()})
    score_path = tmp_path / "only.mid"
    write_score(score_path, Score((NoteEvent(0.5, 69, 100, 0.3),)))
    out, result = run(PluginRegistry(eps), "bell", [], seed=1, out_dir=tmp_path / "r",
                      score_path=score_path)
    assert result.target.audio is None and [n.pitch for n in result.target.percepts] == [69]
    rendered = read_audio(out / "audio" / "target.wav")
    assert rendered.duration_s > 1.0
    assert json.loads((out / "metrics.json").read_text())["count_ok"] == 1.0
