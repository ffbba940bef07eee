import warnings

import pytest

from models.ei_classifier import THESIS_WEIGHTS  # noqa: F401  (re-exported for the tests)


@pytest.fixture(autouse=True)
def _quiet_convergence():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Stochastic Optimizer.*")
        warnings.filterwarnings("ignore", module="control")
        yield
