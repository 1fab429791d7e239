"""A baseline for Play it by Ear (``--learner nearest``): hearing by the nearest babbled percept.

The same babbling, labelling, pitch and latency learning and the same generator G as
:class:`~musician_piano_hand.learner.PlayByEar`, but without the CNN and the MLP: a heard percept
takes the note class (finger) of the babbled percept whose CNN input (pitch-class spectrogram
window, as heard and with the ringing background removed) is nearest in Euclidean distance, and
the intensity class of the babbled percept whose MLP input (energy envelope relative to the
recording's loudest note) is nearest. It measures what the networks add over memorising the
babbling (scikit-learn's 1-nearest-neighbour classifier; cross-validated the same way).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from musician.errors import PluginError
from musician.interfaces import RunContext

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.levels import LevelMap
from musician_piano_hand.learner import (
    N_PROFILES,
    Babbling,
    PerceptModels,
    PlayByEar,
    babbling_level_map,
    babbling_velocity_map,
    cv_splits,
    learning_figures,
    n_keys,
    profile_latencies,
)
from musician_piano_hand.percepts import intensity_input, note_input, with_register

MODEL_FORMAT = "musician_piano_hand/nearest-babble/1"
MODEL_FILES = ("nearest_babble.npz", "nearest_babble.json")


def nearest_classifier(x: np.ndarray, y: np.ndarray) -> Any:
    """A 1-nearest-neighbour classifier (Euclidean) on flattened percepts ``x`` with labels ``y``."""
    from sklearn.neighbors import KNeighborsClassifier

    return KNeighborsClassifier(n_neighbors=1).fit(x.reshape(len(x), -1), y)


def one_hot(labels: np.ndarray, n: int) -> np.ndarray:
    """Class labels as probabilities (n_labels x n)."""
    out = np.zeros((len(labels), n), np.float32)
    out[np.arange(len(labels)), labels.astype(int)] = 1.0
    return out


class NearestModels(PerceptModels):
    """Percept models whose note and intensity classes are those of the nearest babbled percept."""

    def __init__(self, config: PianoHandConfig, note_x: np.ndarray, finger: np.ndarray,
                 level_x: np.ndarray, profile: np.ndarray, class_midi: list[float],
                 latency_s: list[float]) -> None:
        super().__init__(config, None, None, class_midi, latency_s,
                         (int(note_x.shape[2]), int(note_x.shape[3])), int(level_x.shape[1]))
        self.arrays = {"note_x": note_x, "finger": finger, "level_x": level_x, "profile": profile}
        self.notes = nearest_classifier(note_x, finger)
        self.levels = nearest_classifier(level_x, profile)

    def note_probabilities(self, note_x: np.ndarray) -> np.ndarray:
        """The finger of the nearest babbled percept, one-hot (n x 4)."""
        return one_hot(self.notes.predict(note_x.reshape(len(note_x), -1)), n_keys(self.config))

    def level_probabilities(self, level_x: np.ndarray) -> np.ndarray:
        """The profile of the nearest babbled percept, one-hot (n x 4)."""
        return one_hot(self.levels.predict(level_x.reshape(len(level_x), -1)), N_PROFILES)


class NearestBabble(PlayByEar):
    """Babble, then hear a note as the nearest babbled percept; replay as Play it by Ear."""

    def __init__(self, config: PianoHandConfig, instrument: Any, actuator: Any, extractor: Any) -> None:
        super().__init__(config, instrument, actuator, extractor)
        self.figures: dict[str, Any] = {}
        """What :meth:`report` returns: cross-validated accuracies, babbling counts, latencies."""

    def fit(self, experience: Babbling, context: RunContext) -> None:
        """Keep the labelled babbling percepts (and cross-validate the nearest-neighbour rule)."""
        c = self.config
        self.seed = int(context.seed)
        data = self.heard_babbling(experience)
        note_x = note_input(data.windows_db, data.new_db, c).astype(np.float32)
        level_x = with_register(intensity_input(data.new_db, data.reference_db, c),
                                data.note_class, c)
        note_acc, level_acc = [], []
        for train, test in cv_splits(note_x, data.note_class, c.cv_folds, self.seed):
            notes = nearest_classifier(note_x[train], data.note_class[train])
            levels = nearest_classifier(level_x[train], data.profile[train])
            note_acc.append(float(np.mean(notes.predict(note_x[test].reshape(len(test), -1))
                                          == data.note_class[test])))
            level_acc.append(float(np.mean(levels.predict(level_x[test]) == data.profile[test])))
        class_midi = self.babbling_pitches(experience.audio, data)
        latency = profile_latencies(data)
        self.listener.models = NearestModels(c, note_x, data.note_class, level_x, data.profile,
                                             class_midi, latency)
        self.listener.models.level_map = babbling_level_map(c, data)  # the same G
        self.listener.models.velocity_map = babbling_velocity_map(c, data)
        self.figures = learning_figures(note_acc, level_acc, data, latency, self.listener.models)

    def save(self, directory: Path) -> None:
        """The babbled percepts and labels as ``nearest_babble.npz``, the rest as JSON."""
        models = self.listener.models
        if not isinstance(models, NearestModels):
            raise PluginError("the nearest-babble learner has not learnt yet", hint="call fit() first")
        directory = Path(directory)
        np.savez(directory / MODEL_FILES[0], **models.arrays)
        meta = {"format": MODEL_FORMAT, "class_midi": models.class_midi,
                "latency_s": models.latency_s, "report": self.figures,
                "levels": models.level_map.to_json() if models.level_map is not None else None,
                "velocity_map": (models.velocity_map.to_json() if models.velocity_map is not None
                                 else None)}
        (directory / MODEL_FILES[1]).write_text(json.dumps(meta, indent=2))

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s files (no pickles)."""
        directory = Path(directory)
        try:
            meta = json.loads((directory / MODEL_FILES[1]).read_text())
            if meta.get("format") != MODEL_FORMAT:
                raise ValueError(f"format {meta.get('format')!r}")
            arrays = dict(np.load(directory / MODEL_FILES[0], allow_pickle=False))
            models = NearestModels(self.config, arrays["note_x"], arrays["finger"],
                                   arrays["level_x"], arrays["profile"], list(meta["class_midi"]),
                                   list(meta["latency_s"]))
        except (OSError, ValueError, KeyError) as exc:
            raise PluginError(f"{directory} holds no nearest-babble model: {exc}".splitlines()[0],
                              hint="point to a run directory written by --learner nearest") from None
        if meta.get("levels"):
            models.level_map = LevelMap(**meta["levels"])
        if meta.get("velocity_map"):
            models.velocity_map = LevelMap(**meta["velocity_map"])
        self.listener.models = models
        self.figures = dict(meta.get("report", {}))

    def report(self) -> dict[str, Any]:
        """Cross-validated accuracies of the nearest-neighbour rule and the babbling figures."""
        return dict(self.figures)
