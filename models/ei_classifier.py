"""Environment Index classifier (thesis 2.3, Appendix B; thesis-facts).

Training uses scikit-learn (StandardScaler + MLPClassifier, one hidden layer of 100 ReLU units,
adam). The trained scaler and weights are exported to JSON in the layout of the thesis's own
``thesis_ei_mlp.json``; inference is pure numpy, so an FMU needs nothing but numpy.
"""

from __future__ import annotations

import json
from collections import Counter, deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.features import ScanFeatures
from models.stateful import Stateful

FEATURES = ["R_mean_m", "I_mean", "beta = R_mean^2 * I_mean", "PN"]
CLASS_MEANING = {"1": "OD 0 and 0.2", "2": "OD 0.6 and 0.8", "3": "OD 1.3 and 1.5", "4": "OD 1.9"}
DEFAULT_WEIGHTS = Path(__file__).with_name("data") / "ei_mlp.json"
#: The classifier deployed on the thesis robot (a copy of shared/reference/thesis_ei_mlp.json).
THESIS_WEIGHTS = Path(__file__).with_name("data") / "thesis_ei_mlp.json"


def feature_vector(f: ScanFeatures) -> np.ndarray:
    """[R, I, beta, PN]: the four inputs of the deployed network (thesis-facts)."""
    return np.array([f.R, f.I, f.beta, f.PN])


@dataclass(frozen=True)
class MLPWeights:
    scaler_mean: np.ndarray
    scaler_scale: np.ndarray
    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    b2: np.ndarray
    classes: np.ndarray

    @staticmethod
    def load(path: str | Path = DEFAULT_WEIGHTS) -> MLPWeights:
        d = json.loads(Path(path).read_text())
        return MLPWeights(*(np.asarray(d[k], dtype=float) for k in
                            ("scaler_mean", "scaler_scale", "W1", "b1", "W2", "b2")),
                          classes=np.asarray(d["classes"], dtype=int))

    def logits(self, X: np.ndarray) -> np.ndarray:
        Z = (np.atleast_2d(X) - self.scaler_mean) / self.scaler_scale
        H = Z @ self.W1
        H += self.b1
        np.maximum(H, 0.0, out=H)  # thesis Eq. 2.12-2.13
        L = H @ self.W2
        L += self.b2  # thesis Eq. 2.14
        return L

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class labels; argmax of the logits equals argmax of the softmax (Eq. 2.15)."""
        return self.classes[np.argmax(self.logits(X), axis=1)]

    def predict_one(self, f: ScanFeatures) -> int:
        """``predict(feature_vector(f))[0]`` for one scan, without the batch's argmax over
        rows (a scan is classified at 10 Hz)."""
        return int(self.classes[self.logits(feature_vector(f)).argmax()])


def load_named_weights(name: str, data_dir: str | Path | None = None) -> MLPWeights:
    """'lidar-esc' (ours), 'thesis' (the robot's) or a path to a weights JSON."""
    data = Path(data_dir) if data_dir else DEFAULT_WEIGHTS.parent
    named = {"lidar-esc": data / DEFAULT_WEIGHTS.name, "thesis": data / THESIS_WEIGHTS.name}
    path = Path(named.get(name, name))
    if not path.is_file():
        raise ValueError(f"weights must be 'thesis', 'lidar-esc' or a weights JSON file, got "
                         f"{name!r}")
    return MLPWeights.load(path)


def export_weights(scaler, mlp, path: str | Path, about: str) -> None:
    """Write a fitted StandardScaler + MLPClassifier in the thesis JSON layout."""
    doc = {
        "about": about,
        "features": FEATURES,
        "classes": [int(c) for c in mlp.classes_],
        "class_meaning": CLASS_MEANING,
        "scaler_mean": scaler.mean_.tolist(),
        "scaler_scale": scaler.scale_.tolist(),
        "W1": mlp.coefs_[0].tolist(),
        "b1": mlp.intercepts_[0].tolist(),
        "W2": mlp.coefs_[1].tolist(),
        "b2": mlp.intercepts_[1].tolist(),
    }
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")


#: How a tie between labels is broken: "smallest", the robot's (its pred.py line 45,
#: ``Counter(...).most_common(1)`` under Python 2, whose dict lists small integer keys in
#: ascending order, and whose ``heapq.nlargest(1, ...)`` keeps the first of equal counts); or
#: "latest", the most recent of the tied labels.
TIE_RULES = ("smallest", "latest")


def majority(votes, tie: str = "latest") -> int:
    """Most common label; a tie goes to the smallest or the most recent tied label."""
    counts = Counter(votes)
    top = max(counts.values())
    if tie == "smallest":
        return min(v for v in counts if counts[v] == top)
    return next(v for v in reversed(list(votes)) if counts[v] == top)


class VotingEI(Stateful):
    """Classifies each valid scan and publishes the majority of every ``n_votes`` predictions.

    Scans with no valid return are not classified; before the first vote the output is 0.
    """

    def __init__(self, weights: MLPWeights, n_votes: int = 3, tie: str = "smallest") -> None:
        if tie not in TIE_RULES:
            raise ValueError(f"tie must be one of {', '.join(TIE_RULES)}, got {tie!r}")
        self.weights = weights
        self.n_votes = n_votes
        self.tie = tie
        self.pending: deque[int] = deque()
        self.EI = 0

    def step(self, f: ScanFeatures) -> int:
        if f.valid:
            self.pending.append(self.weights.predict_one(f))
            if len(self.pending) == self.n_votes:
                self.EI = majority(self.pending, self.tie)
                self.pending.clear()
        return self.EI
