import os
import warnings

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_checkpoint_key(tmp_path_factory):
    """The checkpoint key (cosim.seal) of the test session, not of the user's account."""
    os.environ["XDG_STATE_HOME"] = str(tmp_path_factory.mktemp("state"))


@pytest.fixture(autouse=True)
def _quiet_convergence():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Stochastic Optimizer.*")
        warnings.filterwarnings("ignore", module="control")
        yield
