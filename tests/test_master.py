import csv
import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cosim.run import run_scenario
from lidar_esc.cli import main
from models.closed_loop import ClosedLoop, LoopConfig
from models.model_guided import EI_WEIGHTS_OF

from .fmu_helpers import REPO, build_foreign, ours

SYSTEM = REPO / "scenarios" / "systems" / "loop.yaml"
PLAIN_TO_COSIM = {"R": "sensor.R", "I": "sensor.I", "beta": "sensor.beta", "PN": "sensor.PN",
                  "FOV": "sensor.FOV", "valid": "sensor.valid", "EI": "ei.EI",
                  "R_ref": "esc.R_ref", "J": "esc.J", "a": "esc.a", "mode": "esc.mode",
                  "v_x": "pid.v_x", "v_y": "pid.v_y", "w_z": "pid.w_z", "x": "carrier.x",
                  "y": "carrier.y", "heading": "carrier.heading"}


@pytest.fixture(scope="module", autouse=True)
def built():
    ours()


def scenario(tmp_path, name="s.yaml", **doc):
    base = {"system": str(SYSTEM), "stop_time": 30.0, "step": 0.1, "seed": 1}
    base.update(doc)
    path = tmp_path / name
    path.write_text(json.dumps(base))  # JSON is YAML
    return path


def read_csv(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("method, controller, od", [("thesis-deployed", "thesis-deployed", 1.3),
                                                    ("improved", "pid", 1.9),
                                                    ("esc-only", "thesis-esc-only", 0.6)])
def test_fmu_cosimulation_equals_the_plain_loop(tmp_path, method, controller, od):
    cfg = LoopConfig(od=od, target="white_paper", start_range_m=3.2, duration_s=60.0,
                     method=method, controller=controller, seed=4, dither_phase=1.1,
                     events=())
    plain = ClosedLoop(cfg).run()
    params = {"sensor.od": od, "sensor.target": "white_paper", "carrier.x0": 10.0 - 3.2,
              "esc.method": method, "pid.controller": controller, "esc.dither_phase": 1.1,
              "ei.weights": EI_WEIGHTS_OF[method]}
    path = scenario(tmp_path, stop_time=60.0, seed=4, parameters=params)
    summary = run_scenario(path, tmp_path / "out", progress=False)
    assert summary["status"] == "completed"
    header, data = read_csv(tmp_path / "out" / "results.csv")
    cosim = {h: data[1:, i] for i, h in enumerate(header)}  # row 0: the FMUs' start values
    np.testing.assert_allclose(cosim["time"], plain["time"], atol=1e-9)
    for ours_name, cosim_name in PLAIN_TO_COSIM.items():
        np.testing.assert_allclose(cosim[cosim_name], plain[ours_name], rtol=0, atol=1e-9,
                                   err_msg=cosim_name)


def test_events_and_metrics_in_the_summary(tmp_path):
    path = scenario(tmp_path, stop_time=40.0, metrics="lidar-esc",
                    parameters={"sensor.od": 1.9, "carrier.x0": 7.0},
                    events=[{"t": 20.0, "set": {"sensor.od": 1.3}}])
    s = run_scenario(path, tmp_path / "o", progress=False)
    header, data = read_csv(tmp_path / "o" / "results.csv")
    assert header[0] == "time" and all("." in h for h in header[1:])
    m = s["metrics"]
    for key in ("settling_time_s", "time_to_optimum_s", "true_optimal_range_m",
                "true_optimal_cost", "final_mean_cost", "final_mean_intensity", "final_mean_pn",
                "final_mean_fov", "final_mean_range_m", "ei_accuracy"):
        assert key in m
    assert m["true_optimal_range_m"] == pytest.approx(2.46, abs=0.05)  # OD 1.3 after the event
    ei = data[:, header.index("ei.EI")]
    t = data[:, 0]
    assert (ei[(t > 10) & (t < 20)] == 4).mean() > 0.9 and (ei[t > 30] == 3).mean() > 0.9
    assert (tmp_path / "o" / "plot.png").exists()


def test_jacobi_is_available_and_differs_by_the_step_delay(tmp_path):
    path = scenario(tmp_path, stop_time=20.0, parameters={"sensor.od": 1.9})
    gs = run_scenario(path, tmp_path / "gs", progress=False)
    jc = run_scenario(path, tmp_path / "jc", algorithm="jacobi", progress=False)
    assert gs["status"] == jc["status"] == "completed"
    _, a = read_csv(tmp_path / "gs" / "results.csv")
    _, b = read_csv(tmp_path / "jc" / "results.csv")
    assert not np.array_equal(a, b)
    assert abs(a[-1, 1] - b[-1, 1]) < 0.5  # same loop, a one-step delay apart


def test_a_slower_component_steps_at_its_own_rate(tmp_path):
    """The speed controller (which declares it handles any step) at 0.3 s; the sensor, EI
    and ESC take one scan per step and refuse any step but 0.1 s."""
    path = scenario(tmp_path, stop_time=6.0, steps={"pid": 0.3}, parameters={"sensor.od": 1.9})
    assert run_scenario(path, tmp_path / "o", progress=False)["status"] == "completed"
    header, data = read_csv(tmp_path / "o" / "results.csv")
    v_x = data[:, header.index("pid.v_x")]
    changes = np.flatnonzero(np.diff(v_x)) + 1  # row c is time 0.1 c
    assert len(changes) >= 3 and all(c % 3 == 0 for c in changes)  # published at t_k + 0.3
    slow_ei = scenario(tmp_path, stop_time=6.0, steps={"ei": 0.3})
    summary = run_scenario(slow_ei, tmp_path / "e", progress=False)
    assert summary["status"] == "failed" and summary["failure"]["component"] == "ei"
    assert "communication step must be 0.1 s, not 0.3" in summary["failure"]["reason"]



@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_resuming_with_outputs_still_to_publish_gives_identical_rows(tmp_path, algorithm):
    """The checkpoints at t = 2 and 4 s fall while the slow speed controller (0.3 s) has
    outputs pending."""
    from cosim.run import resume_run

    path = scenario(tmp_path, stop_time=6.0, steps={"pid": 0.3}, parameters={"sensor.od": 1.9})
    out = tmp_path / "o"
    assert run_scenario(path, out, progress=False, algorithm=algorithm,
                        checkpoint_every=2.0)["status"] == "completed"
    whole = (out / "results.csv").read_bytes()
    doc = json.loads((out / "checkpoint.json").read_text())
    assert doc["k_next"] == 40 and "pid" in doc["pending"]
    assert resume_run(out, progress=False)["status"] == "completed"  # from t = 4 s
    assert (out / "results.csv").read_bytes() == whole


DAHLQUIST = """
    import math
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class Dahlquist(Fmi2Slave):
        '''dx/dt = -k x, integrated exactly over each step.'''

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.k, self.x0, self.x = 1.0, 1.0, 1.0
            self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
            self.register_variable(Real("x", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))

        def exit_initialization_mode(self):
            self.x = self.x0

        def do_step(self, t, h):
            self.x *= math.exp(-self.k * h)
            return True
"""


def test_the_master_runs_an_unrelated_fmu_against_the_analytic_solution(tmp_path):
    fmu = build_foreign(tmp_path, "Dahlquist", DAHLQUIST)
    (tmp_path / "sys.yaml").write_text(
        f"components:\n  d: {{fmu: {fmu.name}, parameters: {{x0: 2.0}}}}\n")
    (tmp_path / "sc.yaml").write_text("system: sys.yaml\nstop_time: 3.0\nstep: 0.05\n"
                                      "parameters: {d.k: 0.7}\nevents:\n"
                                      "  - {t: 2.0, set: {d.k: 1.5}}\n")
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "sc.yaml"), "--out", str(out)]) == 0
    header, data = read_csv(out / "results.csv")
    t, x = data[:, 0], data[:, header.index("d.x")]
    analytic = np.where(t <= 2.0, 2.0 * np.exp(-0.7 * t),
                        2.0 * math.exp(-1.4) * np.exp(-1.5 * (t - 2.0)))
    np.testing.assert_allclose(x, analytic, rtol=1e-12)


@pytest.mark.parametrize("edit, expected", [
    ({"connections": ["sensor.R -> esc.R", "ei.R -> esc.I"]}, "is an input, not an output"),
    ({"connections": ["sensor.valid -> esc.R"]}, "type mismatch, Boolean -> Real"),
    ({"connections": ["sensor.Rr -> esc.R"]}, "did you mean 'R'"),
    ({"connections": ["sensr.R -> esc.R"]}, "did you mean 'sensor'"),
])
def test_bad_connections_are_rejected_before_anything_runs(tmp_path, capsys, edit, expected):
    import yaml

    doc = yaml.safe_load(SYSTEM.read_text())
    for comp in doc["components"].values():
        comp["fmu"] = str((SYSTEM.parent / comp["fmu"]).resolve())
    doc["contracts"] = str((SYSTEM.parent / doc["contracts"]).resolve())
    doc.update(edit)
    (tmp_path / "sys.yaml").write_text(yaml.safe_dump(doc))
    path = scenario(tmp_path, system="sys.yaml")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_set_overrides_and_rejects_non_tunable(tmp_path, capsys):
    path = scenario(tmp_path, stop_time=2.0)
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--set", "sensor.od=1.5"]) == 0
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["scenario"]["parameters"][
        "sensor.od"] == 1.5
    assert main(["run", str(path), "--out", str(tmp_path / "w"), "--set",
                 "ei.weights=lidar-esc"]) == 0
    assert json.loads((tmp_path / "w" / "summary.json").read_text())["scenario"]["parameters"][
        "ei.weights"] == "lidar-esc"
    assert main(["run", str(path), "--out", str(tmp_path / "b"), "--set", "sensor.seed=3"]) == 2
    assert "fixed parameter" in capsys.readouterr().err
    assert main(["run", str(path), "--out", str(tmp_path / "c"), "--set", "sensor.odd=3"]) == 2
    assert "did you mean 'od'" in capsys.readouterr().err


def test_progress_is_quiet_when_not_a_terminal(tmp_path):
    path = scenario(tmp_path, stop_time=3.0)
    out = subprocess.run([sys.executable, "-m", "lidar_esc.cli", "run", str(path), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, check=True)
    assert "\r" not in out.stderr and "\r" not in out.stdout
    assert "results:" in out.stdout


def test_seed_makes_runs_repeatable(tmp_path):
    path = scenario(tmp_path, stop_time=5.0)
    for d, seed in (("a", 1), ("b", 1), ("c", 2)):
        run_scenario(path, tmp_path / d, seed=seed, progress=False)
    text = {d: (tmp_path / d / "results.csv").read_text() for d in "abc"}
    assert text["a"] == text["b"] and text["a"] != text["c"]


def test_scenario_files_in_the_repository_load(tmp_path):
    from cosim.scenario import load_scenario

    files = sorted((REPO / "scenarios").glob("experiment*/*.yaml")) + [
        REPO / "scenarios" / "default.yaml"]
    assert len(files) >= 1 + 42 + 3
    for f in files:
        load_scenario(f)
    _ = textwrap  # keep the import used when the list above changes


def test_one_process_runs_fmus_again_after_an_earlier_extraction_is_gone(tmp_path):
    """Each run extracts and removes its FMUs; a later run of another preset must still work."""
    path = scenario(tmp_path, stop_time=3.0)
    for i, method in enumerate(("thesis-deployed", "improved", "esc-only")):
        s = run_scenario(path, tmp_path / f"r{i}", sets=[f"esc.method={method}"], progress=False)
        assert s["status"] == "completed", s["failure"]

