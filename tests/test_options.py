"""The run options are one table (``cosim.options``): each is a flag of the command line that
reaches the library by its keyword, run.json holds and gives back every one, and the whole
steps they name are counted once, exactly, by the master's ``Clock``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from cosim import checkpoint
from cosim import options as run_options
from cosim.clock import Clock
from cosim.errors import ConfigError
from cosim.run import invocation, resolved
from cosim.scenario import adjusted, load_scenario
from lidar_esc.cli import _run_options, build_parser, cli_words, main

from .fmu_helpers import REPO, as_if_killed, ours

DEFAULT = REPO / "scenarios" / "default.yaml"


def test_the_clock_counts_whole_steps_exactly_as_written():
    clock = Clock(0.0, 0.1)
    assert clock.whole_steps(0.3, "x") == 3 and clock.span(3) == 0.3  # not 0.30000000000000004
    assert clock.whole_steps(240.0, "x", since_t0=True) == 2400
    late = Clock(1.3, 0.1)
    assert late.time(late.whole_steps(61.3, "x", since_t0=True)) == 61.3
    # a billionth of a second past a step, and 0.01 s past one at 10^8 steps: the tolerances
    # of before (1e-9, relative to the number of steps) took both for whole numbers
    for stop, near in ((10.000000001, "10 or 10.1"), (12345678.91, "12345678.9 or 12345679")):
        with pytest.raises(ConfigError, match=f"x: must be a whole number of steps of 0.1 s "
                                              f"from 0 s; use {near}$"):
            clock.whole_steps(stop, "x", since_t0=True)
    with pytest.raises(ConfigError, match="use 0.1 or 0.2$"):
        clock.whole_steps(0.15, "x")
    with pytest.raises(ConfigError, match="use 0.1$"):  # no interval of 0 steps is offered
        clock.whole_steps(0.05, "x")


@pytest.fixture(scope="module")
def loop():
    ours()
    return load_scenario(DEFAULT)


def test_a_scenario_records_its_whole_steps_as_written(loop):
    s = adjusted(loop, output_interval=0.3, stop_time=12.3)
    assert (s.output_every, s.n_steps) == (3, 123)
    record = resolved(dataclasses.replace(s, steps={"carrier": 3}), "gauss-seidel")
    assert (record["output_interval"], record["steps"], record["stop_time"]) == \
        (0.3, {"carrier": 0.3}, 12.3)
    with pytest.raises(ConfigError, match=r"default.yaml: stop_time=10.000000001: must be a "
                                          r"whole number of steps .* use 10 or 10.1$"):
        adjusted(loop, stop_time=10.000000001)


# One value of each kind on the command line, and what the library gets for it.
_CLI_VALUES = {str: (["x"], "x"), float: (["0.5"], 0.5), int: (["3"], 3), bool: ([], True)}


@pytest.mark.parametrize("option", run_options.OPTIONS, ids=lambda o: o.name)
def test_each_option_is_a_flag_that_reaches_the_library_by_its_keyword(option):
    if option.flag is None:
        assert option.name == "start_values"  # the library's only
        return
    typed, value = _CLI_VALUES[option.type]
    if option.choices is not None:
        typed, value = ["jacobi"], "jacobi"
    if option.many:
        typed, value = ["a=b"], (["a=b"] if option.from_cli is None else {"a": "b"})
    parser = build_parser()
    for command in ("run", "live", "check"):
        if command != "run" and option.run_only:
            continue
        args = parser.parse_args([command, "s.yaml", option.flag, *typed])
        assert _run_options(args)[option.name] == value
    if option.type is bool:
        assert cli_words(f"needs {option.name}=True") == f"needs {option.flag}"
    else:
        assert cli_words(f"s.yaml: {option.name}=2: must") == f"s.yaml: {option.flag} 2: must"


def _library_value(option):
    """A value of the option as the library takes it."""
    if dict in option.json_types():
        return {"p": "python:m:C"}
    if option.many:
        return ["a.b=1"]
    if option.choices is not None:
        return "jacobi"
    return {str: "x", float: 0.5, int: 3, bool: True}[option.type]


def test_run_json_holds_every_option_and_gives_each_back(tmp_path):
    given = {o.name: _library_value(o) for o in run_options.OPTIONS}
    doc = json.loads(json.dumps(invocation("s.yaml", plot=False, **given)))
    checkpoint.check_invocation(doc, tmp_path / "run.json")
    back = run_options.of_invocation(doc, run_options.BY_NAME)
    assert back == {k: v if o.to_json is None else o.to_json(v)
                    for k, v, o in ((o.name, given[o.name], o) for o in run_options.OPTIONS)}
    assert back["system"] == str(Path("x").resolve())  # files by their absolute paths
    paths = invocation("s.yaml", input_file="in.csv", swaps={"p": "x.fmu", "q": "python:m:C"})
    assert (paths["options"]["input_file"], paths["swaps"]) == (
        str(Path("in.csv").resolve()), {"p": str(Path("x.fmu").resolve()), "q": "python:m:C"})
    assert set(checkpoint.OPTIONAL_RUN_KEYS) >= {o.name for o in run_options.OPTIONS
                                                  if not o.in_options}
    older = {"scenario": "s.yaml", "plot": True, "algorithm": "jacobi"}  # names no option
    checkpoint.check_invocation(older, tmp_path / "run.json")
    assert run_options.of_invocation(older, ["sets", "swaps", "seed"]) == \
        {"sets": [], "swaps": {}, "seed": None}
    with pytest.raises(TypeError, match="unknown argument 'stop'"):
        invocation("s.yaml", stop=3)


def test_a_run_with_a_relative_input_file_resumes_to_identical_results(tmp_path, monkeypatch):
    """summary.json's record (and so the checkpoint's settings digest) names the input file by
    its absolute path, as run.json does: a resume, reading it by run.json's path, found the
    settings changed and refused to continue."""
    ours()
    monkeypatch.chdir(tmp_path)
    Path("in.csv").write_text("time,sensor.visibility_m\n0,0\n100,0\n")
    assert main(["run", str(DEFAULT), "--stop-time", "10", "--checkpoint-every", "5",
                 "--input-file", "in.csv", "--out", "cut", "--no-plot"]) == 0
    whole = Path("cut", "results.csv").read_bytes()
    Path("cut", "results.csv").write_bytes(b"".join(whole.splitlines(keepends=True)[:70]))
    assert main(["resume", str(as_if_killed(Path("cut")))]) == 0
    assert Path("cut", "results.csv").read_bytes() == whole
