"""The FMUs need only numpy at run time: python-control and scipy stay design and off-line
tools, and the closed forms that replace them inside the FMUs are checked against them."""

import json
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from .fmu_helpers import ours

BLOCKER = """
    import json, sys
    BLOCKED = ("scipy", "control", "matplotlib", "sklearn")

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked: an FMU may import only numpy")

    sys.meta_path.insert(0, Block())
    from fmpy import simulate_fmu

    for fmu, start in json.loads(sys.argv[1]):
        r = simulate_fmu(fmu, stop_time=3.0, step_size=0.1, output_interval=0.1,
                         start_values=start)
        assert len(r) == 31, fmu
    print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)))
"""

# Each FMU, and the paths that used to need scipy: the model look-up of the improved ESC
# (off-line optima) and the sensor beyond OD 1.9 (the detection law's normal CDF).
RUNS = [("LidarSensor", {}), ("LidarSensor", {"od": 2.5, "x": 8.0}), ("EIClassifier", {}),
        ("ModelGuidedESC", {}),
        ("ModelGuidedESC", {"method": "improved", "valid": True, "R": 2.0, "I": 400.0,
                            "PN": 20, "FOV": 0.7, "EI": 2}),
        ("SpeedController", {"controller": "pid", "R": 2.5, "R_ref": 2.0, "mode": 1}),
        ("Carrier", {"v_x": 0.3})]


def test_every_fmu_steps_where_scipy_control_and_matplotlib_cannot_be_imported():
    fmus = ours()
    runs = [(str(fmus[name]), start) for name, start in RUNS]
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(BLOCKER), json.dumps(runs)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.splitlines()[-1]) == []


def test_each_fmu_states_its_run_time_requirement():
    from fmpy import read_model_description

    for fmu in ours().values():
        with zipfile.ZipFile(fmu) as z:
            requirement = z.read("resources/requirements.txt").decode().strip()
        assert requirement.startswith("numpy>=") and ",<" in requirement
        assert requirement in read_model_description(str(fmu)).description


@pytest.mark.parametrize("tau, h", [(0.1, 0.01), (0.25, 0.1), (1.0, 0.05), (0.05, 0.1)])
def test_the_motor_lag_closed_form_equals_python_controls_zoh(tau, h):
    import control

    from models.carrier import motor_lag

    d = control.c2d(control.ss(control.tf([1.0], [tau, 1.0])), h, method="zoh")
    a, b = motor_lag(tau, h)
    assert a == pytest.approx(float(d.A[0, 0]), rel=1e-12)
    assert b == pytest.approx(float(d.B[0, 0] * d.C[0, 0]), rel=1e-12)


def test_the_normal_cdf_equals_scipys():
    from scipy.special import ndtr as reference

    from models.normal import ndtr

    x = np.linspace(-38.0, 38.0, 20001)
    np.testing.assert_allclose(ndtr(x), reference(x), rtol=1e-9, atol=1e-16)


def test_golden_section_finds_the_optimal_ranges_scipys_bounded_brent_finds():
    """Table 5.4's off-line optima, both ways, within the 1e-6 m tolerance both use."""
    from scipy.optimize import minimize_scalar

    from models.cost import cost_preset
    from models.offline import optimal_range, thesis_models

    cost = cost_preset("deployed")
    for od, model in thesis_models().items():
        R, J = optimal_range(model, cost)
        grid = np.arange(0.5, 4.7005, 0.001)
        i = int(np.nanargmin(model.cost(cost, grid)))
        res = minimize_scalar(lambda r, m=model: float(m.cost(cost, r)), method="bounded",
                              bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]),
                              options={"xatol": 1e-6})
        assert R == pytest.approx(float(res.x), abs=2e-6), od
        assert J <= float(res.fun) + 1e-9, od
