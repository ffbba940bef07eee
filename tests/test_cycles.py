"""Explicit cycle breaking (issue 37): a connection with ``delay: 1`` carries the previous
step's value, also when its writer steps first, and is where a cycle is cut; a cycle cut only
by listing order gets one warning line; ``check-system`` names every cut and the algebraic
loops the components' ModelStructure declares.

The components are in-process classes written here (cheap: no FMU is built): ``Count``'s y
counts its steps and adds half its input, ``Echo``'s z is the input it stepped with, and
``Still`` is a Count that declares ``dependencies=""`` (its output changes only in doStep).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError, CycleWarning
from cosim.run import simulate
from cosim.system import load_system
from lidar_esc.cli import main

CLASSES = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Count(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y, self.u = 0.0, 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))

    def do_step(self, t, h):
        self.y = self.y + 1.0 + 0.5 * self.u
        return True


class Still(Count):
    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root


class Echo(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.z, self.u = 0.0, 0.0
        self.register_variable(Real("z", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))

    def do_step(self, t, h):
        self.z = self.u
        return True
'''


def _system(tmp: Path, comps: dict[str, str], conns: list[str], name: str = "sys.yaml") -> Path:
    (tmp / "boxes.py").write_text(CLASSES)
    body = "components:\n" + "".join(f"  {n}: {{python: 'boxes.py:{c}'}}\n"
                                     for n, c in comps.items())
    body += "connections:\n" + "".join(f"  - {c}\n" for c in conns)
    (tmp / name).write_text(body)
    return tmp / name


def _run(tmp: Path, system: Path, algorithm: str = "gauss-seidel") -> dict:
    scenario = tmp / f"{system.stem}_s.yaml"
    scenario.write_text(f"system: {system.name}\nstop_time: 1.0\nstep: 0.1\n")
    return simulate(scenario, algorithm=algorithm)


def _loaded(path: Path) -> tuple[object, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        system = load_system(path)
    return system, [str(w.message) for w in caught if issubclass(w.category, CycleWarning)]


def test_a_delayed_connection_whose_writer_steps_first_reads_the_previous_step(tmp_path):
    """w steps before r (no cycle orders them otherwise): without a delay r steps with w's
    new y, with ``delay: 1`` with the y of the row before, exactly; Jacobi reads that anyway."""
    plain = _run(tmp_path, _system(tmp_path, {"w": "Count", "r": "Echo"}, ["w.y -> r.u"]))
    delayed_system = _system(tmp_path, {"w": "Count", "r": "Echo"},
                             ["'w.y -> r.u': {delay: 1}"], "delayed.yaml")
    delayed = _run(tmp_path, delayed_system)
    y = np.arange(11.0)  # w.y after k steps (its u is unconnected)
    np.testing.assert_array_equal(plain["w.y"], y)
    np.testing.assert_array_equal(plain["r.z"][1:], y[1:])
    np.testing.assert_array_equal(delayed["w.y"], y)
    np.testing.assert_array_equal(delayed["r.z"][1:], y[:-1])  # one step late
    jacobi = _run(tmp_path, delayed_system, "jacobi")
    np.testing.assert_array_equal(jacobi["r.z"], delayed["r.z"])


def test_a_reordered_cycle_changes_the_results_until_a_delay_says_where_it_is_cut(tmp_path):
    """a <-> b listed a, b and b, a: different results and one warning line each; with
    'b.y -> a.u' delayed, the same results both ways and no warning."""
    runs, said = {}, {}
    for delay in ("", ": {delay: 1}"):
        cut = f"'b.y -> a.u'{delay}"
        for listing in (("a", "b"), ("b", "a")):
            path = _system(tmp_path, {n: "Count" for n in listing}, ["a.y -> b.u", cut],
                           f"{''.join(listing)}{bool(delay)}.yaml")
            _, said[(delay, listing)] = _loaded(path)
            runs[(delay, listing)] = _run(tmp_path, path)
    assert not np.array_equal(runs[("", ("a", "b"))]["a.y"], runs[("", ("b", "a"))]["a.y"])
    for listing, first in ((("a", "b"), "a"), (("b", "a"), "b")):
        (line,) = said[("", listing)]
        other = "b" if first == "a" else "a"
        assert f"{first} -> {other} -> {first} at '{other}.y -> {first}.u'" in line, line
        assert "listing order" in line and "{delay: 1}" in line, line
    delayed = runs[(": {delay: 1}", ("a", "b"))]
    for key in ("a.y", "b.y"):
        np.testing.assert_array_equal(delayed[key], runs[(": {delay: 1}", ("b", "a"))][key])
    assert said[(": {delay: 1}", ("a", "b"))] == said[(": {delay: 1}", ("b", "a"))] == []
    # a steps first, with b's y of the step before: a_k+1 = a_k + 1 + b_k / 2, b_k+1 = ...
    a, b = [0.0], [0.0]
    for _ in range(10):
        a.append(a[-1] + 1.0 + 0.5 * b[-1])
        b.append(b[-1] + 1.0 + 0.5 * a[-1])
    np.testing.assert_array_equal(delayed["a.y"], a)
    np.testing.assert_array_equal(delayed["b.y"], b)


def test_check_system_names_each_cut_and_the_algebraic_loops(tmp_path, capsys):
    """Listing order, delay and the declared feedthrough, as check-system prints them."""
    cycle = _system(tmp_path, {"a": "Count", "b": "Count"}, ["a.y -> b.u", "b.y -> a.u"])
    still = _system(tmp_path, {"a": "Still", "b": "Count", "c": "Echo"},
                    ["a.y -> b.u", "'b.y -> a.u': {delay: 1}", "b.y -> c.u"], "still.yaml")
    assert main(["check-system", str(cycle), "--import"]) == 0
    out, err = capsys.readouterr()
    assert "cycle a -> b -> a: cut at 'b.y -> a.u' (listing order)" in out
    assert "algebraic loops" in out and "'a.y -> b.u' -> 'b.y -> a.u'" in out
    (line,) = [line for line in err.splitlines() if "cycle" in line]  # (and units unchecked)
    assert line.startswith("lidar-esc: warning: ") and "by listing order" in line, err
    assert main(["check-system", str(still), "--import"]) == 0
    out, err = capsys.readouterr()
    assert "step order: a, b, c" in out
    assert "cycle a -> b -> a: cut at 'b.y -> a.u' (delay: 1)" in out
    assert "algebraic loops: none" in out  # a declares that its y depends on no input
    assert "cycle" not in err
    assert main(["info", str(still), "--import"]) == 0
    out = capsys.readouterr().out
    assert "  b.y -> a.u (delay: 1)" in out and "cut at 'b.y -> a.u' (delay: 1)" in out
    cycle.write_text(cycle.read_text() + "order: [b, a]\n")  # an explicit order: no warning
    system, said = _loaded(cycle)
    from cosim.cycles import cut_lines

    assert "cycle b -> a -> b: cut at 'a.y -> b.u' (the system's order:)" in cut_lines(system)
    assert said == []


def test_the_loop_cuts_its_cycles_by_delay_at_the_carriers_pose():
    """The shipped loop: no listing-order warning; the carrier's pose is what is delayed."""
    from cosim.cycles import cut_lines

    system, said = _loaded(Path(__file__).parents[1] / "scenarios" / "systems" / "loop.yaml")
    assert said == [] and system.warnings == []
    delayed = sorted(str(c) for c in system.connections if c.delay)
    assert delayed == ["carrier.heading -> pid.heading", "carrier.heading -> sensor.heading",
                       "carrier.x -> sensor.x", "carrier.y -> sensor.y"]
    lines = cut_lines(system)
    assert lines[0] == "step order: sensor, ei, esc, pid, carrier"
    assert all(line.endswith("(delay: 1)") for line in lines[1:-1]) and len(lines) == 4
    assert lines[-1].startswith("algebraic loops: none")


def test_a_delay_survives_a_subsystems_connector_and_two_on_one_way_are_refused(tmp_path):
    (tmp_path / "sub.yaml").write_text(
        "inputs: {u: null}\noutputs: {y: null}\ncomponents:\n  e: {python: 'boxes.py:Echo'}\n"
        "connections:\n  - 'u -> e.u': {delay: 1}\n  - e.z -> y\n")
    path = _system(tmp_path, {"w": "Count"}, ["w.y -> s.u", "s.y -> w.u"])
    text = path.read_text().replace("connections:", "  s: {system: sub.yaml}\nconnections:")
    path.write_text(text)
    system, said = _loaded(path)
    assert [(str(c), c.delay) for c in system.connections] == [("w.y -> s.e.u", 1),
                                                              ("s.e.z -> w.u", 0)]
    assert said == []
    path.write_text(text.replace("- w.y -> s.u", "- 'w.y -> s.u': {delay: 1}"))
    with pytest.raises(ConfigError, match="each delay one step.*keep one of the delays"):
        load_system(path)


@pytest.mark.parametrize("entry, needles", [
    ("'a.y -> b.u': {delay: 2}", ["connections[0]", "'a.y -> b.u'", "delay must be 0 or 1",
                                  "got 2"]),
    ("'a.y -> b.u': {delay: true}", ["delay must be 0 or 1", "got True"]),
    ("'a.y -> b.u': {delay: '1'}", ["delay must be 0 or 1", "got '1'"]),
    ("'a.y -> b.u': {delays: 1}", ["unknown key 'delays'", "delay"]),
], ids=["two-steps", "a-boolean", "a-text", "a-misspelt-key"])
def test_a_bad_delay_is_one_line_naming_the_file_and_the_connection(tmp_path, capsys, entry,
                                                                    needles):
    path = _system(tmp_path, {"a": "Count", "b": "Echo"}, [entry])
    assert main(["check-system", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "sys.yaml" in err, err
    assert all(n in err for n in needles), err


def test_a_component_a_cycle_feeds_steps_after_the_cycle_even_when_listed_first():
    """r reads b of the cycle a <-> b and is listed first: the cycle is cut inside itself
    (before a) and r steps last, reading b's new value; aa1592d's rule stepped r first, which
    cut 'b.y -> r.u', a connection on no cycle."""
    from cosim.cycles import cuts, step_order
    from cosim.specs import Connection

    conns = [Connection("a", "y", "b", "u"), Connection("b", "y", "a", "u"),
             Connection("b", "y", "r", "u")]
    order = step_order(["r", "a", "b"], conns)
    assert order == ["a", "b", "r"]
    (cut,) = cuts(["r", "a", "b"], conns, order, explicit=False)
    assert (str(cut.connections[0]), cut.by, cut.cycle) == ("b.y -> a.u", "listing", ("a", "b"))
