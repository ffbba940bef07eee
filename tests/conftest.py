import os
import warnings

# One BLAS/OpenMP thread per test process, set before anything loads numpy (children inherit
# it): `make test` already runs one pytest-xdist worker per core, so a second thread per
# worker only contends for a core, and OpenBLAS's idle threads spin. The results are the same
# (tests/test_ei.py regenerates the committed weights either way); the CPU time is not.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402

from .processes import reaped  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _private_checkpoint_key(tmp_path_factory):
    """The checkpoint key (cosim.seal) of the test session, not of the user's account."""
    os.environ["XDG_STATE_HOME"] = str(tmp_path_factory.mktemp("state"))


@pytest.fixture
def children():
    """Append each child process a test starts: it is stopped and waited for when the test
    ends, however it ends (a failed wait or assertion leaves no process behind)."""
    with reaped() as procs:
        yield procs


@pytest.fixture(autouse=True)
def _quiet_convergence():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Stochastic Optimizer.*")
        warnings.filterwarnings("ignore", module="control")
        yield


# The slowest modules, slowest first (about 20 to 50 s each on a quiet two-core machine).
# `make test` runs pytest-xdist with --dist loadfile, which hands whole modules to its two
# workers, by default the modules with the most tests first: the single-test README walk
# and the 50 s reproduction went last, and one worker ran them alone at the end. Here the
# modules go out in this order, then the others in file-name order; the tests within a
# module keep theirs.
SLOWEST_FIRST = ("test_reproduce.py", "test_c_host_valgrind.py", "test_sweep.py",
                 "test_c_host.py", "test_reliability.py", "test_hostile.py", "test_readme.py",
                 "test_sweep_scheduler.py", "test_ei.py", "test_master.py", "test_hostile2.py",
                 "test_swaps.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest as is


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist's --no-loadscope-reorder
        config.option.loadscopereorder = False
