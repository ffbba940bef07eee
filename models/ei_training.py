"""Training data and training of the EI classifier on simulated data-collection scans."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from models.collect import collect
from models.thesis_tables import EI_OF_OD, THESIS_ODS

# The two Experiment I targets. Adding matte metal drops held-out accuracy to about 85 %:
# [R, I, beta, PN] cannot tell a dim target from a strong attenuation (see the README).
TRAINING_TARGETS = ("wooden_door", "white_paper")


@dataclass(frozen=True)
class Dataset:
    X: np.ndarray  # [R, I, beta, PN] per valid scan
    y: np.ndarray  # EI label
    od: np.ndarray
    target: np.ndarray
    sweep: np.ndarray  # index of the collect sweep a scan came from (for vote grouping)


def collect_dataset(seeds, targets=TRAINING_TARGETS, ods=THESIS_ODS,
                    max_m: float = 4.7) -> Dataset:
    """Valid scans of collect sweeps, 0.5 m to ``max_m``, for every target, OD and seed."""
    X, y, od_col, tgt, sweep = [], [], [], [], []
    k = 0
    for seed in seeds:
        for target in targets:
            for od in ods:
                for r in collect(od, target, seed=int(seed) * 1000 + k, max_m=max_m):
                    if r["valid"]:
                        X.append((r["R"], r["I"], r["beta"], r["PN"]))
                        y.append(EI_OF_OD[od])
                        od_col.append(od)
                        tgt.append(target)
                        sweep.append(k)
                k += 1
    return Dataset(np.array(X), np.array(y), np.array(od_col), np.array(tgt), np.array(sweep))


def train(seed: int = 0, train_seeds=(1, 2), hidden: int = 100, max_iter: int = 300):
    """StandardScaler + MLPClassifier as thesis Appendix B, on simulated scans."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier
    from sklearn.preprocessing import StandardScaler

    data = collect_dataset(train_seeds)
    scaler = StandardScaler().fit(data.X)
    mlp = MLPClassifier(hidden_layer_sizes=(hidden,), activation="relu", solver="adam",
                        alpha=1e-4, learning_rate_init=1e-3, max_iter=max_iter, tol=1e-6,
                        n_iter_no_change=20, random_state=seed)
    with warnings.catch_warnings():
        # A fixed epoch budget is the point (deterministic, thesis-like); adam's notice is noise.
        warnings.simplefilter("ignore", ConvergenceWarning)
        mlp.fit(scaler.transform(data.X), data.y)
    return scaler, mlp, data


def vote_accuracy(predict, data: Dataset, n_votes: int = 3) -> tuple[float, np.ndarray, dict]:
    """Accuracy of the majority of consecutive ``n_votes`` predictions within each sweep.

    Returns (accuracy, 4x4 confusion matrix [true, predicted], accuracy per OD).
    """
    from models.ei_classifier import majority

    pred = predict(data.X)
    truth, voted, ods = [], [], []
    for s in np.unique(data.sweep):
        idx = np.flatnonzero(data.sweep == s)
        for j in range(0, len(idx) - n_votes + 1, n_votes):
            g = idx[j: j + n_votes]
            truth.append(data.y[g[0]])
            voted.append(majority(pred[g]))
            ods.append(data.od[g[0]])
    truth, voted, ods = map(np.array, (truth, voted, ods))
    cm = np.zeros((4, 4), dtype=int)
    np.add.at(cm, (truth - 1, voted - 1), 1)
    per_od = {float(o): float((voted[ods == o] == truth[ods == o]).mean()) for o in np.unique(ods)}
    return float((voted == truth).mean()), cm, per_od
