"""Property-based: the scenario loader returns a Scenario or raises ConfigError, nothing else."""

import copy

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.errors import ConfigError
from cosim.scenario import KEYS, Scenario, load_scenario

from .fmu_helpers import REPO, ours

BASE = yaml.safe_load((REPO / "scenarios" / "default.yaml").read_text())
BASE["system"] = str(REPO / "scenarios" / "systems" / "loop.yaml")

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=6)
keys = st.one_of(st.sampled_from(sorted(KEYS)), st.text(max_size=10))
refs = st.one_of(st.sampled_from(["sensor.od", "esc.method", "carrier.x0", "pid.v_x",
                                  "sensor.seed", "nope.x", "sensor"]), st.text(max_size=10))


@st.composite
def mutated(draw):
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        action = draw(st.sampled_from(["set", "delete", "param", "event"]))
        if action == "set":
            doc[draw(keys)] = draw(values)
        elif action == "delete" and doc:
            doc.pop(draw(st.sampled_from(sorted(doc, key=str))))
        elif action == "param":
            doc.setdefault("parameters", {})
            if isinstance(doc["parameters"], dict):
                doc["parameters"][draw(refs)] = draw(values)
        else:
            doc["events"] = [{"t": draw(values), "set": {draw(refs): draw(values)}}]
    return doc


def check(tmp_path, text: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    try:
        assert isinstance(load_scenario(path), Scenario)
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc).strip()


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=mutated())
def test_mutated_scenarios_load_or_raise_the_one_error_type(tmp_path, doc):
    ours()
    check(tmp_path, yaml.safe_dump(doc, allow_unicode=True))


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=200))
def test_random_text_loads_or_raises_the_one_error_type(tmp_path, text):
    check(tmp_path, text)


def test_yaml_is_data_not_code(tmp_path):
    check(tmp_path, "!!python/object/apply:os.system ['echo pwned']\n")
    assert not (tmp_path / "pwned").exists()
