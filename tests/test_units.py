"""Units as FMI 2.0 2.2.2 and SSP 1.0 define them, and YAML connection transformations
(issue 34): the tests' C Stopper (y = t) feeds the Probe (y = 0.5 u + 1) through a YAML
system, with the units of s.y and p.u varied. Gauss-Seidel steps s first, so at row k the
Probe reads y = t_k; the expected results are hand computations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.run import simulate
from cosim.system import load_system
from cosim.transforms import UnitNote

from .c_build import probe_fmu, stopper_fmu
from .unit_fmus import with_units

T = np.arange(11) * 0.1
BASE = {"m": '<BaseUnit m="1"/>', "mm": '<BaseUnit m="1" factor="0.001"/>',
        "K": '<BaseUnit K="1"/>', "degC": '<BaseUnit K="1" offset="273.15"/>',
        "kW": "", "rpm": "", "s": '<BaseUnit s="1"/>'}


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("unit_c")
    return {"stopper": stopper_fmu(tmp), "probe": probe_fmu(tmp), "dir": tmp}


def _system(tmp: Path, plain: dict, src_unit: str | None, dst_unit: str | None,
            connection: str = "s.y -> p.u", extra: str = "") -> Path:
    def unit_copy(name: str, var: str, unit: str | None) -> Path:
        if unit is None:
            return plain[name]
        return with_units(plain[name], tmp / f"{name}_{unit}.fmu",
                          {unit: BASE[unit], **({} if unit == "m" else {"m": BASE["m"]})},
                          {var: unit})
    s, p = unit_copy("stopper", "y", src_unit), unit_copy("probe", "u", dst_unit)
    (tmp / "sys.yaml").write_text(f"components:\n  s: {{fmu: {s}}}\n  p: {{fmu: {p}}}\n"
                                  f"connections:\n  - {connection}\n{extra}")
    (tmp / "sc.yaml").write_text("system: sys.yaml\nstop_time: 1.0\nstep: 0.1\n"
                                 "record: [p.y]\n")
    return tmp / "sc.yaml"


@pytest.mark.parametrize("src, dst, u, note", [
    ("mm", "m", T / 1000, "converts mm -> m: x 0.001"),
    ("degC", "K", T + 273.15, "converts degC -> K: x 1.0 + 273.15"),
    ("m", "mm", T * 1000, "converts m -> mm: x 1000.0"),
    ("m", "m", T, None),
], ids=["factor", "offset", "inverse-factor", "same"])
def test_units_of_the_same_si_exponents_connect_through_their_conversion(
        tmp_path, plain, src, dst, u, note):
    scenario = _system(tmp_path, plain, src, dst)
    with pytest.warns(UnitNote) if note else _no_warning() as seen:
        y = simulate(scenario)["p.y"]
    np.testing.assert_allclose(y, 0.5 * u + 1.0, rtol=1e-15, atol=1e-15)
    if note:
        assert [str(w.message).split(": ", 2)[-1] for w in seen] == [note]


def _no_warning():
    import warnings

    class Quiet:
        def __enter__(self):
            self.cm = warnings.catch_warnings()
            self.cm.__enter__()
            warnings.simplefilter("error")
            return []

        def __exit__(self, *exc):
            return self.cm.__exit__(*exc)

    return Quiet()


def test_units_without_base_unit_connect_by_name_or_with_one_warning(tmp_path, plain):
    scenario = _system(tmp_path, plain, "kW", "rpm")
    system = load_system(tmp_path / "sys.yaml")
    assert len(system.warnings) == 1 and "no BaseUnit" in system.warnings[0]
    assert "'s.y -> p.u'" in system.warnings[0]
    np.testing.assert_allclose(simulate(scenario)["p.y"], 0.5 * T + 1.0, rtol=1e-15)
    _system(tmp_path, plain, "kW", None)  # s.y in kW, p.u without a unit: the old warning
    assert "declares no unit" in load_system(tmp_path / "sys.yaml").warnings[0]


def test_suppressed_conversion_refuses_other_units_unless_a_factor_joins_them(tmp_path, plain):
    _system(tmp_path, plain, "mm", "m", "s.y -> p.u: {convert: false}")
    with pytest.raises(ConfigError, match="unit conversion is suppressed"):
        load_system(tmp_path / "sys.yaml")
    scenario = _system(tmp_path, plain, "mm", "m", "s.y -> p.u: {convert: false, factor: 2}")
    with pytest.warns(UnitNote, match="by the connection's own factor 2.0"):
        y = simulate(scenario)["p.y"]
    np.testing.assert_allclose(y, 0.5 * 2 * T + 1.0, rtol=1e-15)  # the factor, not 0.001


def test_a_yaml_connection_applies_its_factor_and_offset(tmp_path, plain):
    scenario = _system(tmp_path, plain, None, None, "s.y -> p.u: {factor: -3, offset: 0.25}")
    np.testing.assert_allclose(simulate(scenario)["p.y"], 0.5 * (0.25 - 3 * T) + 1.0,
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("unit, factor", [("mm", "0"), ("mm", "NaN"), ("mm", "INF")])
def test_a_unit_factor_of_zero_nan_or_infinity_is_bad_input(tmp_path, plain, unit, factor):
    BASE["bad"] = f'<BaseUnit m="1" factor="{factor}"/>'
    try:
        _system(tmp_path, plain, "bad", "m")
    finally:
        del BASE["bad"]
    with pytest.raises(ConfigError, match=f"unit bad has factor {float(factor)!r}"):
        load_system(tmp_path / "sys.yaml")


@pytest.mark.parametrize("connection, needle", [
    ("s.y -> p.u: {factor: .nan}", "factor must be a finite number"),
    ("s.y -> p.u: {gain: 2}", "unknown key 'gain'"),
    ("s.y -> p.u: {convert: 'no'}", "convert must be true or false"),
    ("s.y -> p.u: 2", "must map to {factor"),
])
def test_a_bad_transformation_is_one_line(tmp_path, plain, connection, needle):
    _system(tmp_path, plain, None, None, connection)
    with pytest.raises(ConfigError, match=needle) as info:
        load_system(tmp_path / "sys.yaml")
    assert "sys.yaml: connections[0]" in str(info.value)


def test_a_subsystems_connector_in_the_contracts_unit_converts_into_its_inner_end(
        tmp_path, plain):
    """A subsystem connector x declared in m (defined by the system's contracts, not by its
    FMU) feeds the Probe's u in mm: the inner connection converts (x 1000, one note) and the
    Probe reads y_s * 1000; without the contracts m says nothing of its dimension: one
    warning and no conversion."""
    probe = with_units(plain["probe"], tmp_path / "p_mm.fmu", {"mm": BASE["mm"]}, {"u": "mm"})
    (tmp_path / "sub.yaml").write_text(
        f"inputs: {{x: m}}\noutputs: {{out: null}}\ncomponents:\n  p: {{fmu: {probe}}}\n"
        "connections: [x -> p.u, p.y -> out]\n")
    (tmp_path / "c.yaml").write_text("units: {m: {m: 1}}\nslots:\n  sub:\n    variables:\n"
                                     "      x: {causality: input, type: Real, unit: m}\n")
    for contracts, scale in (("contracts: c.yaml\n", 1000.0), ("", 1.0)):
        (tmp_path / "sys.yaml").write_text(
            f"{contracts}components:\n  s: {{fmu: {plain['stopper']}}}\n"
            "  sub: {system: sub.yaml}\nconnections: [s.y -> sub.x]\n")
        (tmp_path / "sc.yaml").write_text("system: sys.yaml\nstop_time: 1.0\nstep: 0.1\n"
                                          "record: [sub.p.y]\n")
        with pytest.warns(UnitNote if contracts else UserWarning) as seen:
            y = simulate(tmp_path / "sc.yaml")["sub.p.y"]
        lines = [str(w.message) for w in seen]
        if contracts:
            assert any("connection 'x -> p.u': converts m -> mm: x 1000.0" in t for t in lines)
        else:
            assert any("no BaseUnit" in t and "'x -> p.u'" in t for t in lines), lines
        np.testing.assert_allclose(y, 0.5 * scale * T + 1.0, rtol=1e-15)
