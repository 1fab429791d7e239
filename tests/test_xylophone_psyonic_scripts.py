"""The xylophone_psyonic result scripts read sweep cells as a user's sweep writes them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[1] / "plugins" / "xylophone_psyonic" / "scripts"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cell_table_groups_a_sweeps_set_values_apart_from_the_default(tmp_path, capsys):
    cells = {"learner=ppo__target=amp045_013__seed=0": 0.066,
             "learner=ppo__target=amp045_013__seed=1": 0.108,
             "learner=ppo__train_steps=60000__weight_shape=2.0__target=amp045_013__seed=0": 0.154,
             "learner=ppo__train_steps=60000__weight_shape=2.0__target=amp045_013__seed=1": 0.092}
    for name, amplitude in cells.items():
        (tmp_path / "cells" / name).mkdir(parents=True)
        metrics = {"amplitude_error": amplitude, "timing_error_ms": 10.0, "hit_count_accuracy": 1.0,
                   "dtw_shape_distance": 0.7, "melody_loudness_error": 0.1,
                   "melody_one_strike_fraction": 1.0, "melody_clipped_notes": 0}
        (tmp_path / "cells" / name / "metrics.json").write_text(json.dumps(metrics))
    (tmp_path / "cells" / "learner=ppo__target=amp06_05__seed=0").mkdir()  # unfinished: no metrics
    assert _load("cell_table").main([str(tmp_path)]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| amp")]
    assert len(rows) == 2
    by_learner = {row.split(" | ")[1]: row for row in rows}
    assert set(by_learner) == {"ppo", "ppo train_steps=60000 weight_shape=2.0"}
    assert "| 2 | 0.087 ±" in by_learner["ppo"]
    assert "| 2 | 0.123 ±" in by_learner["ppo train_steps=60000 weight_shape=2.0"]


def _figures(amplitude: float, trial_return: float = 15.0) -> dict[str, float]:
    return {"amplitude_error": amplitude, "timing_error_ms": 10.0, "hit_count_accuracy": 1.0,
            "dtw_shape_distance": 0.7, "melody_loudness_error": 0.1,
            "melody_one_strike_fraction": 1.0, "kept_trial_return": trial_return}


def test_paired_cells_reads_a_run_directory_and_applies_the_rule(tmp_path, capsys):
    import torch

    run = tmp_path / "run"
    (run / "experience").mkdir(parents=True)
    metrics = {k: v for k, v in _figures(0.10).items() if k != "kept_trial_return"}
    (run / "metrics.json").write_text(json.dumps({**metrics, "selected_env_steps": 55000}))
    selector = {"history": [], "best_reward": 16.25, "best_steps": 55000, "last_steps": 105000,
                "pending_steps": None}
    torch.save({"meta": json.dumps({"selector": selector})}, run / "experience" / "ppo_checkpoint.pt")
    script = _load("paired_cells")
    assert script.run_figures(run, replay=False)["kept_trial_return"] == 16.25

    def study(candidate_amplitudes: list[float]) -> Path:
        path = tmp_path / "study.json"
        path.write_text(json.dumps({
            "default": {f"r/{s}": _figures(a) for s, a in enumerate([0.10, 0.12, 0.08])},
            "candidate": {f"r/{s}": _figures(a) for s, a in enumerate(candidate_amplitudes)}}))
        return path

    assert script.main([str(study([0.09, 0.13, 0.08])), "--rule"]) == 0
    out = capsys.readouterr().out
    assert "rule over 3 cells: ACCEPTED" in out and "| r | 1 | 0.120 / 0.130 |" in out
    assert script.main([str(study([0.15, 0.18, 0.12])), "--rule"]) == 0  # worse on every cell
    out = capsys.readouterr().out
    assert "REJECTED" in out and "amplitude_error: paired interval on the worse side" in out
    assert script.main([str(tmp_path / "missing.json")]) == 2


def test_melody_replay_plays_a_saved_policy_and_refuses_bad_input(tmp_path, capsys):
    """melody_replay.py: a saved strike (a scripted one here, standing in for a cell's PPO
    policy) replays the dev melody from its cell and prints its per-note scores; a cell that was
    never trained or an unknown melody is one error line and exit 2."""
    import json

    import numpy as np

    from musician.audio_io import write_audio
    from musician.types import Audio

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference

    script = _load("melody_replay")
    assert script.main([str(tmp_path), "--targets", "amp06_013", "--seeds", "0"]) == 2
    assert "no trained cell" in capsys.readouterr().err
    assert script.main([str(tmp_path), "--targets", "x", "--melody", "scale"]) == 2
    assert "--melody" in capsys.readouterr().err
    notes, _ = script.melody_and_rng("random:16", 3, 5, XylophoneConfig())
    assert len(notes) == 5 and set(notes) <= set(XylophoneConfig().bar_notes)
    assert script.melody_and_rng("random:16", 4, 5, XylophoneConfig())[0] == notes
    for bad in (["--seeds", "3-1"], ["--seeds", "0-2,x"], ["--notes", "0"]):
        assert script.main([str(tmp_path), "--targets", "amp06_013"] + bad) == 2
        assert capsys.readouterr().err.startswith("error: ")
    twinkle, _ = script.melody_and_rng("twinkle", 0, 1, XylophoneConfig())
    assert twinkle[:4] == (84, 84, 91, 91) and len(twinkle) == XylophoneConfig().twinkle_notes
    # a cell with a saved (untrained) policy: the melody is played and scored note by note
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner, new_policy
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig()
    cell = tmp_path / "cells" / "learner=ppo__target=amp06_013__seed=0"
    (cell / "model").mkdir(parents=True)
    (cell / "audio").mkdir()
    write_audio(cell / "audio" / "target.wav",
                Audio(read_reference("amp06_013.wav", 44100).astype(np.float32), 44100))
    env = XylophoneEnv(config=config)
    learner = PPOLearner(config, Xylophone(config), PsyonicArm(config), StrikePercepts(config))
    learner.policy = new_policy(config, env.observation_space, env.action_space)
    env.close()
    learner.save(cell / "model")
    assert script.main([str(tmp_path), "--targets", "amp06_013", "--seeds", "0"]) == 2
    assert "cannot read the cell's configuration" in capsys.readouterr().err
    from musician.config import to_dict

    (cell / "config.json").write_text(json.dumps(to_dict(config)))
    assert script.cell_config(cell) == config
    out = tmp_path / "rows.json"
    args = [str(tmp_path), "--targets", "amp06_013", "--seeds", "0", "--melody", "random:16",
            "--notes", "3"]
    assert script.main(args + ["--out", str(out)]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [n[0] for n in row["notes"]] == list(script.melody_and_rng("random:16", 0, 3, config)[0])
    assert set(row["lifts_mm"].values()) == {0.0}
    assert json.loads(out.read_text())[0]["melody_loudness_error"] == row["melody_loudness_error"]
    # the melody's error is its notes' mean |peak / target - 1| (an unstruck note: 1)
    relative = [n[2] for n in row["notes"]]
    assert abs(row["melody_loudness_error"] - np.mean([abs(r - 1.0) for r in relative])) < 1e-4
    assert script.main(args + ["--lift-trials", "1"]) == 0
    calibrated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert len(set(calibrated["lifts_mm"].values())) == 1  # pooled: one height for the melody
    assert set(calibrated["lifts_mm"].values()) <= set(script.LIFTS_MM)


def test_cell_table_pairs_two_learners_over_the_references_both_have_finished(tmp_path, capsys):
    """While one learner's sweep is still running, the paired row over all references compares
    the same references: here only amp045_013, where ppo is 0.05 below scripted on each seed
    (on amp06_05, which scripted has not reached, ppo's error is 0.5)."""
    amplitudes = {("ppo", "amp045_013"): (0.10, 0.12, 0.14),
                  ("scripted", "amp045_013"): (0.15, 0.17, 0.19),
                  ("ppo", "amp06_05"): (0.5, 0.5, 0.5)}
    for (learner, target), per_seed in amplitudes.items():
        for seed, amplitude in enumerate(per_seed):
            cell = tmp_path / "cells" / f"learner={learner}__target={target}__seed={seed}"
            cell.mkdir(parents=True)
            metrics = {"amplitude_error": amplitude, "timing_error_ms": 10.0,
                       "hit_count_accuracy": 1.0, "dtw_shape_distance": 0.7,
                       "melody_loudness_error": 0.1, "melody_one_strike_fraction": 1.0,
                       "melody_clipped_notes": 0}
            (cell / "metrics.json").write_text(json.dumps(metrics))
    assert _load("cell_table").main([str(tmp_path), "--paired", "ppo,scripted"]) == 0
    paired = [line for line in capsys.readouterr().out.splitlines()
              if line.startswith("| ppo - scripted (paired)")]
    assert len(paired) == 1
    assert paired[0].split(" | ")[1].startswith("-0.05 [")


def test_training_episodes_records_one_episode_per_mark_from_the_seed(monkeypatch):
    """The training-episode recorder (the real robot's training episodes' counterpart) measures
    the episode that ends after each mark, as many as asked, and the same seed gives the same
    episodes; the simulated floor sits near the calibrated noise floor."""
    monkeypatch.syspath_prepend(str(SCRIPTS))  # it imports calibrate_robot beside it
    script = _load("training_episodes")
    first = script.record_training("ppo_authors", 3, last_step=270, every=90)
    assert [e["step"] for e in first] == [90, 180, 270]
    assert all(e["seed"] == 3 for e in first)
    from musician_xylophone_psyonic.config import XylophoneConfig

    config = XylophoneConfig()
    for entry in first:
        assert abs(entry["floor_db"] - config.noise_db) < 4 * config.noise_spread_db
        assert all(0.0 < p <= 1.0 for p in entry["strike_peaks"])
    again = script.record_training("ppo_authors", 3, last_step=270, every=90)
    assert [e["floor_db"] for e in again] == [e["floor_db"] for e in first]
    assert [e["strike_peaks"] for e in again] == [e["strike_peaks"] for e in first]


def test_mallet_buzz_hears_a_bar_struck_again_every_28_ms_and_counts_the_buzzs_impacts(
        tmp_path, monkeypatch):
    """A bar struck again and again every 28 ms ripples at about 35 Hz in its fundamental's
    envelope; the same decay without the re-strikes does not. The buzz's impacts are the soft
    ones 24-32 ms after the impact before; a run directory that is not one is refused in a line."""
    import numpy as np
    import pytest

    monkeypatch.syspath_prepend(str(SCRIPTS))  # it imports calibrate_robot and melody_replay
    buzz_script = _load("mallet_buzz")
    sr, f0 = 44100, 1989.0
    t = np.arange(int(1.5 * sr)) / sr
    rng = np.random.default_rng(0)

    def strike(start_s: float, amplitude: float, phase: float) -> np.ndarray:
        on = t >= start_s
        out = np.zeros_like(t)
        out[on] = amplitude * np.exp(-2.0 * (t[on] - start_s)) * np.sin(
            2 * np.pi * f0 * (t[on] - start_s) + phase)
        return out

    plain = strike(0.1, 0.5, 0.0) + 1e-3 * rng.standard_normal(len(t))
    buzzing = plain + sum(strike(0.1 + 0.028 * k, 0.06, rng.uniform(0, 2 * np.pi))
                          for k in range(1, 12))
    smooth, rippled = (buzz_script.envelope_ripple(y, sr, f0) for y in (plain, buzzing))
    assert smooth < 2.5 and rippled > 2 * smooth
    assert buzz_script.envelope_ripple(plain[:int(0.2 * sr)], sr, f0) is None  # too short
    impacts = [(0.1, 95, 3.0), (0.128, 95, 0.4), (0.156, 95, 0.35), (0.3, 95, 0.4),
               (0.328, 95, 1.2)]
    assert buzz_script.buzz_impacts(impacts) == 2  # not the one 144 ms later, nor the fast one
    with pytest.raises(SystemExit, match="cannot replay .*config.json"):
        buzz_script.play_run(tmp_path, 1, 0, {})
