import warnings

import pytest

SHARED = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared"
THESIS_WEIGHTS = SHARED / "reference" / "thesis_ei_mlp.json"


@pytest.fixture(autouse=True)
def _quiet_convergence():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Stochastic Optimizer.*")
        warnings.filterwarnings("ignore", module="control")
        yield
