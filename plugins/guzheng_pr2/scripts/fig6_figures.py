"""Both Fig. 6 figures of finished ``guzheng_pr2`` run directories, from their saved records.

``projection_error_mm`` / ``plucks_to_1mm`` (every validated onset of a string's note, as the
run's metrics) and ``projection_error_geometry_mm`` / ``plucks_to_1mm_geometry`` (the geometry
stage's onsets only, as the paper's Fig. 6), through the plugin's evaluator. For run directories
written before the second pair was reported.

Run from the repository root::

    python plugins/guzheng_pr2/scripts/fig6_figures.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.evaluator import GuzhengEvaluator, fig6_figures

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", type=Path)
    evaluator = GuzhengEvaluator(GuzhengConfig(), instrument=None)
    for run_dir in parser.parse_args().run_dirs:
        model = next(run_dir.rglob("guzheng_model.json"), None)
        if model is None:
            parser.exit(2, f"error: {run_dir} holds no guzheng_model.json (not a finished run)\n")
        records = json.loads(model.read_text(encoding="utf-8"))["records"]
        report = {"records": records,
                  "explored": sorted({int(r["string"]) for r in records if r.get("phase") == "geometry"})}
        (every, to_1mm), (paper, to_1mm_paper) = (fig6_figures(evaluator.projection_curves(report, g))
                                                  for g in (False, True))
        print(f"{run_dir}: projection_error_mm {_text(every, 3)} / plucks_to_1mm {_text(to_1mm, 0)}; "
              f"projection_error_geometry_mm {_text(paper, 3)} / "
              f"plucks_to_1mm_geometry {_text(to_1mm_paper, 0)}")


def _text(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


if __name__ == "__main__":
    main()
