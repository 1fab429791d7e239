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
