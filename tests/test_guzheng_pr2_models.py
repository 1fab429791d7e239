"""guzheng_pr2's validity labels and explored loudness range, on hand-made data (no simulation)."""

from __future__ import annotations

import numpy as np

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.learner import from_unit, gps_from_records


def _record(u, valid, config, loudness=40.0):
    eta, dy, dz, rho = from_unit(np.asarray(u, float), config)
    return {"phase": "avpe", "string": 12, "direction": 1, "eta": eta, "delta_y": dy, "delta_z": dz,
            "rho": rho, "valid": valid, "loudness": loudness if valid > 0 else None}


def test_plucks_that_overloaded_the_string_teach_v_invalid():
    """V's label counts a pluck judged valid but sensed above the safe string force as invalid
    (the same rule for AVPE and random): a model fed such plucks does not call that place valid,
    while the same plucks within the force do."""
    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",))
    rng = np.random.default_rng(4)
    place = rng.uniform(0.4, 0.6, (12, 4))
    grid = np.array([[0.5, 0.5, 0.5, 0.5]])
    seen = {}
    for force in (4.0, config.max_string_force_n + 2.0):
        records = [{**_record(u, 1, config), "peak_force_n": force} for u in place]
        v, _ = gps_from_records(config, records, (12, 1), ("avpe",))
        seen[force] = float(v.validity(grid)[0])
    assert seen[4.0] > 0.9 and seen[config.max_string_force_n + 2.0] < 0.1, seen


def test_a_direction_never_valid_gives_no_0_db_end_to_the_explored_range():
    """A string plucked validly only inwards: its explored loudness range (and so the target
    stage's levels) comes from the valid inward plucks (40-60 dB), not from the outward loudness
    model, which has no data and predicts its 0 dB prior (dev seed 10 targeted 0 and 15 dB)."""
    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), mc_candidates=200)
    learner = GuzhengLearner(config, GuzhengInstrument(config), KukaPlectrum(config),
                             GuzhengPercepts(config))
    rng = np.random.default_rng(5)
    records = []
    for u in rng.uniform(0.0, 1.0, (40, 4)):
        records.append({**_record(u, 1, config, 40.0 + 20.0 * u[1]), "peak_force_n": 3.0})
        records.append({**_record(u, -1, config), "direction": -1, "peak_force_n": 3.0})
    learner.fit(records, None)
    low, high = learner.loudness_range(12)
    assert 38.0 <= low < high <= 62.0, (low, high)
    # asked for 0 dB, only the outward prior would win: the choice never sees it
    assert learner.choose(12, 0.0, np.random.default_rng(0)).direction == 1


def test_a_string_never_plucked_validly_falls_back_to_a_range_without_error():
    """A string whose plucks were all invalid in both directions: its explored range is the
    documented fallback (30 dB without any heard loudness), not an error in the target stage."""
    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), mc_candidates=200)
    learner = GuzhengLearner(config, GuzhengInstrument(config), KukaPlectrum(config),
                             GuzhengPercepts(config))
    rng = np.random.default_rng(6)
    records = [{**_record(u, -1, config), "direction": d, "peak_force_n": 3.0}
               for u in rng.uniform(0.0, 1.0, (20, 4)) for d in (1, -1)]
    learner.fit(records, None)
    assert learner.loudness_range(12) == (30.0, 30.0)


def test_target_std_weight_keeps_a_target_pluck_near_the_loudness_data():
    """``target_std_weight = 1`` (the least (D mean - level)^2 + D std^2): a level in the
    middle of a string's range is met by a pluck where D has many plucks, not one where it has few
    and predicts little more than its prior. Session 13's dev runs: targets chosen far from D's
    data (D std in the top third) were heard 3.3-3.8 dB louder than D predicted, near it
    (bottom third) 0.4-1.1 dB."""
    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import GuzhengLearner, normalise
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    rng = np.random.default_rng(7)
    base = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), mc_candidates=400)
    units = rng.uniform(0.0, 1.0, (150, 4))
    units[:120, 0] *= 0.5  # 120 plucks on the head's half of the string, 30 on the other
    units[120:, 0] = 0.5 + 0.5 * units[120:, 0]
    records = [{**_record(u, 1, base), "loudness": 40.0 + 20.0 * u[1], "peak_force_n": 3.0}
               for u in units]
    chosen = {}
    for weight in (0.0, 1.0):
        config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), mc_candidates=400,
                               target_std_weight=weight)
        learner = GuzhengLearner(config, GuzhengInstrument(config), KukaPlectrum(config),
                                 GuzhengPercepts(config))
        learner.fit(records, None)
        stds, misses = [], []
        for k in range(8):
            cmd = learner.choose(12, 50.0, np.random.default_rng(k))
            x = normalise(cmd.eta, cmd.delta_y_m, cmd.delta_z_m, cmd.rho_rad, config)[None]
            mean, std = learner.models[f"12:{cmd.direction}"][1].predict(x)
            stds.append(float(std[0]))
            misses.append(abs(float(mean[0]) - 50.0))
        chosen[weight] = (float(np.mean(stds)), misses)
    assert chosen[1.0][0] < 0.7 * chosen[0.0][0], chosen
    # w = 0 is V-C's rule: from the same candidates (the same rng), D's mean nearest the level
    assert all(m0 <= m1 + 1e-9 for m0, m1 in zip(chosen[0.0][1], chosen[1.0][1])), chosen


def test_the_planners_monte_carlo_candidates_come_from_the_runs_seed(tmp_path):
    """The explored range (the target stage's levels) and the melody's plucks are searched over
    Monte-Carlo candidates drawn from the run's seed: the same seed gives the same range, another
    seed another draw (before session 27 every seed drew the same candidates, so the spread over
    seeds in ``musician verify`` left that variance out)."""
    import json

    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import MODEL_NAME, GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), mc_candidates=200)

    def learner_of_seed(seed):
        learner = GuzhengLearner(config, GuzhengInstrument(config), KukaPlectrum(config),
                                 GuzhengPercepts(config))
        rng = np.random.default_rng(5)
        records = [{**_record(u, 1, config, 40.0 + 20.0 * u[1]), "peak_force_n": 3.0}
                   for u in rng.uniform(0.0, 1.0, (40, 4))]
        learner.fit(records, None)
        learner.save(tmp_path)
        model = json.loads((tmp_path / MODEL_NAME).read_text(encoding="utf-8"))
        (tmp_path / MODEL_NAME).write_text(json.dumps({**model, "seed": seed}), encoding="utf-8")
        learner.load(tmp_path)
        return learner

    first, again, other = (learner_of_seed(s).loudness_range(12) for s in (0, 0, 1))
    assert first == again
    assert first != other
    assert all(38.0 <= v <= 62.0 for v in first + other), (first, other)
