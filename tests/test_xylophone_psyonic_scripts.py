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
