"""What FMPy and OMSimulator users expect of the master: input signals from CSV with FMPy's
semantics, tolerance, no FMI call nothing needs, one instance per run, FMI 1.0 refused in one
line, and the info, check and plot commands, a fresh default --out, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from cosim.errors import ConfigError
from cosim.fmufile import read_fmu
from cosim.run import run_scenario, simulate
from lidar_esc.cli import main

from .fmu_helpers import REPO, build_foreign, ours

ECHO = """
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

    C, D, T = Fmi2Variability.continuous, Fmi2Variability.discrete, Fmi2Variability.tunable


    class Echo(Fmi2Slave):
        '''Outputs what it was given: a continuous Real, an Integer, a Boolean and a tunable
        Real; the tolerance it was set up with (-1: none); how many instances its class made,
        and how many reads it got in Initialization Mode.'''

        made = 0

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            Echo.made += 1
            self.r = self.r_out = self.p = self.p_out = self.tol = 0.0
            self.i = self.i_out = self.init_reads = self.instances = 0
            self.b = self.b_out = False
            self.initializing = False
            out = Fmi2Causality.output
            for name, kind, var in (("r", Real, C), ("i", Integer, D), ("b", Boolean, D)):
                self.register_variable(kind(name, causality=Fmi2Causality.input, variability=var))
                self.register_variable(kind(name + "_out", causality=out, variability=var))
            self.register_variable(Real("p", causality=Fmi2Causality.parameter, variability=T))
            self.register_variable(Real("p_out", causality=out, variability=D))
            self.register_variable(Real("tol", causality=out, variability=D))
            self.register_variable(Integer("instances", causality=out, variability=D))
            self.register_variable(Integer("init_reads", causality=out, variability=D))

        def setup_experiment(self, start_time, stop_time, tolerance):
            self.tol = -1.0 if tolerance is None else tolerance

        def enter_initialization_mode(self):
            self.initializing = True

        def exit_initialization_mode(self):
            self.initializing = False
            self.instances = Echo.made

        def get_real(self, vrs):
            self.init_reads += self.initializing
            return super().get_real(vrs)

        def do_step(self, t, h):
            self.r_out, self.i_out, self.b_out, self.p_out = self.r, self.i, self.b, self.p
            return True
"""

SIGNALS = """time,r,i,b,p
0,0,0,0,1
0.5,1,2,1,1
1.0,1,2,1,1
1.0,-1,5,0,3
2.0,0.5,5,0,3
"""


@pytest.fixture(scope="module")
def echo(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("echo")
    return build_foreign(tmp, "Echo", ECHO)


def _one(tmp: Path, fmu: Path, extra: str = "") -> Path:
    (tmp / "sys.yaml").write_text(f"components:\n  echo: {{fmu: {fmu}}}\n")
    (tmp / "in.csv").write_text(SIGNALS)
    (tmp / "s.yaml").write_text(f"system: sys.yaml\nstop_time: 2.0\nstep: 0.1\n{extra}")
    return tmp / "s.yaml"


def test_input_signals_follow_fmpys_semantics_linear_held_and_events(tmp_path, echo):
    scenario = _one(tmp_path, echo, "inputs: in.csv\n")
    ours_ = simulate(scenario)
    fmpy_ = simulate_fmu(str(echo), stop_time=2.0, step_size=0.1, output_interval=0.1,
                         input=read_csv(tmp_path / "in.csv"),
                         output=["r_out", "i_out", "b_out", "p_out"])
    for name in ("r_out", "i_out", "b_out", "p_out"):
        assert np.allclose(ours_[f"echo.{name}"], fmpy_[name].astype(float), rtol=0,
                           atol=1e-12), name
    t = ours_["time"]
    r = ours_["echo.r_out"]
    # A row shows what the step that ended there was given: the input at the step before.
    assert r[t == 0.3] == pytest.approx(0.4) and r[t == 1.5] == pytest.approx(-0.4)  # linear
    assert ours_["echo.i_out"][t == 1.1] == 5 and ours_["echo.p_out"][t == 0.7] == 1  # held


def test_an_input_file_may_not_drive_a_connected_input(tmp_path):
    (tmp_path / "in.csv").write_text("time,ei.R\n0,1\n")
    with pytest.raises(ConfigError, match="ei.R is driven by a connection"):
        simulate(REPO / "scenarios" / "default.yaml", input_file=tmp_path / "in.csv")


def test_the_tolerance_reaches_setup_experiment(tmp_path, echo):
    scenario = _one(tmp_path, echo)
    assert simulate(scenario, stop_time=0.2)["echo.tol"][-1] == -1.0  # FMPy: none declared
    assert simulate(scenario, stop_time=0.2, relative_tolerance=1e-7)["echo.tol"][-1] == 1e-7


def test_one_instance_per_run_and_no_read_in_initialization_without_connections(tmp_path, echo):
    r = simulate(_one(tmp_path, echo), stop_time=0.2)
    assert r["echo.init_reads"][-1] == 0
    first = r["echo.instances"][-1]
    again = simulate(_one(tmp_path, echo), stop_time=0.2)["echo.instances"][-1]
    assert again == first + 1  # one more instance for one more run: no preflight instance


def test_an_fmi_1_fmu_is_refused_in_one_line_saying_why(tmp_path):
    md = ('<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="1.0" '
          'modelName="m" modelIdentifier="m" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" '
          'numberOfContinuousStates="0" numberOfEventIndicators="0"><ModelVariables/>'
          '<Implementation><CoSimulation_StandAlone><Capabilities/></CoSimulation_StandAlone>'
          '</Implementation></fmiModelDescription>')
    fmu = tmp_path / "old.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", md)
    with pytest.raises(ConfigError, match="is an FMI 1.0 FMU; the master runs FMI 2.0 and 3.0"):
        read_fmu(fmu, "sys.yaml")


def test_record_and_output_interval_choose_the_rows_and_columns(tmp_path):
    ours()
    out = tmp_path / "o"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--out", str(out),
                 "--stop-time", "3", "--record", "sensor.R", "carrier.x",
                 "--output-interval", "0.5"]) == 0
    lines = (out / "results.csv").read_text().splitlines()
    assert lines[0] == "time,sensor.R,carrier.x"
    assert [x.split(",")[0] for x in lines[1:]] == ["0.0", "0.5", "1.0", "1.5", "2.0", "2.5",
                                                    "3.0"]


def test_info_lists_variables_with_units_and_starts_and_the_connections(capsys):
    ours()
    assert main(["info", str(REPO / "scenarios" / "default.yaml")]) == 0
    out = capsys.readouterr().out
    assert "R [m, 0 to 10] = 0" in out and "carrier.x -> sensor.x" in out
    assert "at t=60 s sets sensor.od = 0.6" in out


def test_check_runs_every_preflight_check_and_writes_nothing(tmp_path, capsys, monkeypatch):
    ours()
    monkeypatch.chdir(tmp_path)
    assert main(["check", str(REPO / "scenarios" / "default.yaml")]) == 0
    assert "every check passes" in capsys.readouterr().out and not list(tmp_path.iterdir())
    assert main(["check", str(REPO / "scenarios" / "default.yaml"), "--set",
                 "sensor.target=cardboard"]) == 2
    assert "rejected its parameters" in capsys.readouterr().err


def test_the_default_out_is_a_fresh_folder_named_on_the_terminal(tmp_path, capsys, monkeypatch):
    ours()
    monkeypatch.chdir(tmp_path)
    scenario = str(REPO / "scenarios" / "default.yaml")
    assert main(["run", scenario, "--stop-time", "1"]) == 0
    assert main(["run", scenario, "--stop-time", "1"]) == 0
    folders = sorted((tmp_path / "runs").iterdir())
    printed = capsys.readouterr().out
    assert len(folders) == 2 and all(f.name.startswith("default-") for f in folders)
    assert all(f"{f.relative_to(tmp_path)}/results.csv" in printed for f in folders)


def test_resuming_a_completed_run_says_so_and_changes_nothing(tmp_path, capsys):
    ours()
    out = tmp_path / "o"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--out", str(out),
                 "--stop-time", "2", "--checkpoint-every", "1"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["resume", str(out)]) == 0
    assert "already completed; nothing to resume" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_plot_draws_a_run_again_from_its_folder(tmp_path):
    ours()
    out = tmp_path / "o"
    run_scenario(REPO / "scenarios" / "default.yaml", out, stop_time=70.0, progress=False)
    (out / "plot.png").unlink()
    assert main(["plot", str(out)]) == 0 and (out / "plot.png").stat().st_size > 10_000
    assert main(["plot", str(out), "--vars", "carrier.x", "esc.mode"]) == 0
    assert (out / "vars.png").is_file()
    units = json.loads((out / "summary.json").read_text())["units"]
    assert units["carrier.x"] == "m" and units["esc.J"] == "1" and "esc.mode" not in units
    assert main(["plot", str(out), "--vars", "carrier.xx"]) == 2


def test_the_run_plot_keys_its_band_keeps_its_legend_off_the_data_and_marks_the_od():
    from lidar_esc.plotting import run_figure

    t = np.arange(0, 10.05, 0.1)
    fig = run_figure(t, np.full_like(t, 2.0), np.where(t > 0, 2.1, 0.0), np.ones_like(t),
                     np.where(t < 5, 1, 2), changes=[(5.0, "OD 0.6")], y=t / 10)
    ax = fig.axes[0]
    legend = ax.get_legend()
    assert {"EI 1", "EI 2"} <= {x.get_text() for x in legend.get_texts()}
    assert legend.get_bbox_to_anchor().x0 > ax.get_window_extent().x1  # beside, not over
    assert min(ax.lines[1].get_xdata()) > 0  # R_ref from the first step, not its start value 0
    assert any(line.get_xdata()[0] == 5.0 for line in ax.lines[2:])  # the OD change
    assert any(a.get_ylabel() == "carrier y (m)" for a in fig.axes)
    assert [a.get_ylabel() for a in fig.axes[:1]] == ["range (m)"]


def test_the_run_plot_draws_J_from_the_esc_first_cost_not_its_start_value():
    from lidar_esc.plotting import run_figure

    t = np.arange(0, 10.05, 0.1)
    J = np.where(t < 0.25, 0.0, 40.0 + t)  # 0, its start value, until the first cost at 0.3 s
    fig = run_figure(t, np.full_like(t, 2.0), np.full_like(t, 2.1), J, np.ones_like(t))
    cost = next(a for a in fig.axes if a.get_ylabel() == "cost J (1)")
    assert min(cost.lines[0].get_xdata()) == pytest.approx(0.3)
    assert min(cost.lines[0].get_ydata()) > 40


def test_vars_plot_labels_each_axis_with_its_unit_and_leaves_the_start_row_out():
    from lidar_esc.replot import vars_figure

    t = np.arange(0, 1.05, 0.1)
    cols = {"time": t, "sensor.R": np.where(t > 0, 2.5, 0.0), "esc.mode": np.zeros_like(t),
            "odd.$x$": t}
    fig = vars_figure(cols, {"sensor.R": "m", "odd.$x$": "$m$"})
    assert [a.get_ylabel() for a in fig.axes] == ["sensor.R (m)", "esc.mode", "odd.$x$ ($m$)"]
    assert min(fig.axes[0].lines[0].get_ydata()) == 2.5  # no start value 0
    fig.canvas.draw()  # a '$' from the files is text, not mathtext that fails to parse


def test_a_long_column_is_drawn_through_its_envelope_with_its_extremes():
    from lidar_esc.replot import vars_figure

    t = np.arange(1_000_001) * 0.1
    y = np.sin(t / 7.0)
    y[[5, 123_456, 999_999]] = (9.0, -9.0, 4.0)  # single-sample spikes a thinned line must keep
    line = vars_figure({"time": t, "p.y": y}).axes[0].lines[0]
    drawn = line.get_ydata()
    assert len(drawn) <= 4_001  # 2 a bucket (+ the tail): memory of the drawing is bounded
    assert drawn.max() == 9.0 and drawn.min() == -9.0 and 4.0 in drawn
    assert np.all(np.diff(line.get_xdata()) > 0)  # in time order


def test_an_error_costs_no_dask_import():
    code = ("import sys; from lidar_esc.cli import main; "
            "c = main(['run', 'no-such-scenario.yaml']); "
            "print(c, any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.split() == ["2", "False"]


def test_exit_codes_runtime_failure_1_checks_failed_3_internal_error_1(monkeypatch, capsys):
    from cosim.errors import RunsFailedError
    from lidar_esc import cli

    monkeypatch.setattr(cli, "_cmd_info", lambda args: (_ for _ in ()).throw(
        RunsFailedError("2 of 4 runs did not complete")))
    assert main(["info", "x"]) == 1
    monkeypatch.setattr(cli, "_cmd_info", lambda args: (_ for _ in ()).throw(ValueError("bug")))
    assert main(["info", "x"]) == 1
    assert "internal error: ValueError: bug" in capsys.readouterr().err
    import lidar_esc.reproduce.report as report

    monkeypatch.setattr(report, "reproduce", lambda *a, **k: (None, False))
    assert main(["reproduce", "--out", "unused", "--seeds", "1"]) == 3
    assert "some acceptance checks FAIL" in capsys.readouterr().out
