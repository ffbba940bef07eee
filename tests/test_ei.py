import json

import numpy as np
import pytest

from models.ei_classifier import (
    DEFAULT_WEIGHTS,
    THESIS_WEIGHTS,
    MLPWeights,
    VotingEI,
    export_weights,
    majority,
)
from models.ei_training import collect_dataset, train, vote_accuracy
from models.features import NO_RETURN, ScanFeatures


@pytest.fixture(scope="module")
def trained():
    return train(seed=0)


@pytest.fixture(scope="module")
def held_out():
    """Scans of a seed that training (seeds 1 and 2) never saw."""
    return collect_dataset(seeds=(7,))


def test_numpy_inference_equals_scikit_learn_predict(trained, held_out, tmp_path):
    scaler, mlp, data = trained
    path = tmp_path / "w.json"
    export_weights(scaler, mlp, path, "test")
    w = MLPWeights.load(path)
    np.testing.assert_array_equal(w.predict(held_out.X),
                                  mlp.predict(scaler.transform(held_out.X)))


def test_train_ei_regenerates_the_committed_weights(trained, tmp_path):
    scaler, mlp, _ = trained
    path = tmp_path / "w.json"
    export_weights(scaler, mlp, path, "test")
    fresh, committed = json.loads(path.read_text()), json.loads(DEFAULT_WEIGHTS.read_text())
    for key in ("scaler_mean", "scaler_scale", "W1", "b1", "W2", "b2"):
        np.testing.assert_allclose(fresh[key], committed[key], rtol=1e-9, atol=1e-12)


def test_committed_classifier_is_95_percent_accurate_after_the_vote(held_out):
    acc, cm, per_od = vote_accuracy(MLPWeights.load().predict, held_out)
    assert acc >= 0.95, (acc, cm, per_od)


def test_thesis_weights_load_in_the_same_layout():
    w = MLPWeights.load(THESIS_WEIGHTS)
    assert w.W1.shape == (4, 100) and w.W2.shape == (100, 4)
    np.testing.assert_allclose(w.scaler_mean, [2.6655, 563.84, 3711.5, 19.008], rtol=1e-3)
    ours = json.loads(DEFAULT_WEIGHTS.read_text())
    assert set(json.loads(THESIS_WEIGHTS.read_text())) <= set(ours)


def test_majority_vote_and_ties():
    assert majority([2, 3, 2]) == 2
    assert majority([1, 2, 3]) == 3  # all differ: the newest wins
    assert majority([3, 1, 2], tie="smallest") == 1  # the robot's rule


def test_voting_ei_publishes_every_three_valid_scans():
    w = MLPWeights.load()
    v = VotingEI(w)
    f = ScanFeatures(R=1.6, I=400.0, beta=1.6**2 * 400, PN=20, FOV=0.45, valid=True)
    assert v.step(f) == 0 and v.step(NO_RETURN) == 0 and v.step(f) == 0
    ei = v.step(f)
    assert ei in (1, 2, 3, 4)
    assert v.step(f) == ei and v.step(f) == ei  # holds until the next full vote
