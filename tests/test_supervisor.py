from dataclasses import replace

import pytest

from models.supervisor import ALGORITHM_1, Mode, Supervisor, SupervisorParams

TABLE = (4.7, 3.34, 2.1, 1.56)


def started(ei=4, R=3.0, params=ALGORITHM_1, **kw):
    s = Supervisor(replace(params, lookup=TABLE, **kw))
    for _ in range(7):  # Algorithm 1: the initial EI is the majority of 7 samples
        d = s.step(R, True, ei)
    return s, d


def test_the_robot_looks_up_the_latest_ei_and_ignores_ei_once_its_esc_runs():
    """twist.py/controllers.py: Lookup() takes the latest prediction; flag_initial then stays
    set, so no EI change and no range error brings the look-up back."""
    s = Supervisor(SupervisorParams(lookup=TABLE))
    assert s.step(2.5, True, 4).R_lookup == 1.56
    assert s.step(2.5, True, 2).R_lookup == 3.34  # one sample moves the target
    d = s.step(3.2, True, 2)
    assert d.mode == Mode.LOOKUP and not d.reinit_esc  # armed: the hand-over comes next
    d = s.step(3.2, True, 3)
    assert d.mode == Mode.ESC and d.reinit_esc
    for ei, R in ((4, 3.2), (4, 3.2), (4, 3.2), (1, 0.9), (3, 4.7)):  # errors up to 2.4 m
        d = s.step(R, True, ei)
        assert d.mode == Mode.ESC and not d.reinit_esc


def test_the_robot_protection_releases_without_hysteresis():
    s = Supervisor(SupervisorParams(lookup=TABLE))
    s.step(4.5, True, 1)
    assert s.step(4.85, True, 1).mode == Mode.PROTECT
    assert s.step(4.79, True, 1).mode == Mode.ESC


def test_initial_lookup_then_esc_within_delta0_with_reinit():
    s, d = started(ei=4, R=3.0)
    assert d.mode == Mode.LOOKUP and d.R_lookup == 1.56
    d = s.step(1.9, True, 4)  # |1.9 - 1.56| <= 0.4
    assert d.mode == Mode.ESC and d.reinit_esc
    d = s.step(1.8, True, 4)
    assert d.mode == Mode.ESC and not d.reinit_esc


def test_fallback_to_lookup_beyond_delta1():
    s, _ = started(ei=4, R=1.6)
    assert s.step(1.6, True, 4).mode == Mode.ESC
    assert s.step(1.56 + 1.6, True, 4).mode == Mode.LOOKUP


def test_a_confirmed_ei_change_reinitializes_through_lookup():
    s, _ = started(ei=4, R=1.6)
    s.step(1.6, True, 4)
    assert s.step(1.6, True, 3).mode == Mode.ESC  # one differing sample is not a change
    s.step(1.6, True, 3)
    d = s.step(1.6, True, 3)
    assert d.mode == Mode.LOOKUP and d.R_lookup == 2.1
    d = s.step(2.0, True, 3)
    assert d.mode == Mode.ESC and d.reinit_esc


@pytest.mark.parametrize("R, valid, v", [(4.9, True, 0.2), (0.6, True, -0.3), (0.0, False, 0.2)])
def test_protection_overrides_at_the_limits(R, valid, v):
    s, _ = started(ei=1, R=4.0)
    d = s.step(R, valid, 1)
    assert d.mode == Mode.PROTECT and d.v_protect == v


def test_no_return_approaches_by_dead_reckoning_and_stops_at_the_near_limit():
    """A scan with no return means too weak a signal (fog, a dim target, a filter) or a target
    beyond the PSD limit: approach from the last valid range, at most to r_protect_min."""
    s, _ = started(ei=4, R=1.0)
    s.step(1.0, True, 4)
    v = [s.step(0.0, False, 0, dt=0.1).v_protect for _ in range(30)]
    # 0.3 m to go at 0.2 m/s: 15 scans of approach, then it waits at the limit
    assert v[:15] == [0.2] * 15 and set(v[16:]) == {0.0}
    assert s.step(0.75, True, 4).mode == Mode.PROTECT  # Algorithm 1's hysteresis (chosen)
    assert s.step(1.2, True, 4).mode != Mode.PROTECT


def test_esc_only_never_uses_the_table():
    s = Supervisor(replace(ALGORITHM_1, lookup=TABLE, use_lookup=False))
    d = s.step(3.0, True, 0)
    assert d.mode == Mode.ESC and d.reinit_esc
    for ei in (4, 4, 4, 3, 3, 3, 3):
        d = s.step(3.0, True, ei)
        assert d.mode == Mode.ESC and not d.reinit_esc


def test_bad_thresholds_are_rejected():
    with pytest.raises(ValueError):
        SupervisorParams(delta0=0.5, delta1=0.4)


def test_a_return_lost_inside_the_near_limit_backs_off_to_it_and_waits():
    s, _ = started(ei=4, R=1.0)
    s.step(0.4, True, 4)  # too close: protection
    v = [s.step(0.0, False, 0, dt=0.1).v_protect for _ in range(20)]
    # 0.3 m back to 0.7 m at 0.3 m/s: 10 scans, then it waits
    assert v[:10] == [-0.3] * 10 and set(v[11:]) == {0.0}
