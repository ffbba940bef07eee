import math

import numpy as np
import pytest

from models.carrier import CarrierParams, OmniCarrier, wheel_matrix
from models.pid_design import closed_loop, design_pid, loop_margins
from models.speed_controller import (
    DeployedSpeedLaw,
    DiscretePID,
    PIDParams,
    heading_hold,
    speed_law,
)
from models.supervisor import Mode


def test_deployed_law_and_its_schedules():
    law = DeployedSpeedLaw()
    v = law.step(0.5, Mode.LOOKUP, 0.3)  # e_prev = 0: u = 0.075 + 0.075 + 0.1 = 0.25
    assert v == pytest.approx(0.25)
    law = DeployedSpeedLaw()
    assert law.step(0.1, Mode.ESC, 0.3) == pytest.approx(2 * 0.05)  # |u| < 0.15 -> 2u
    law = DeployedSpeedLaw()
    assert law.step(0.01, Mode.ESC, 0.3) == 0.0  # dead band |u| < 0.01
    law = DeployedSpeedLaw()
    assert law.step(3.0, Mode.LOOKUP, 0.3) == pytest.approx(0.1 * 1.5)  # |u| >= 0.8 -> 0.1u
    assert heading_hold(0.2) == pytest.approx(-math.sin(0.1))


def test_esc_only_speed_node_bounds_and_its_missing_branch():
    """The robot's ESC-only node: bounds 0.3 and 0.6 instead of 0.4 and 0.8, and for
    |u| >= 1.2 no branch at all, so the carrier keeps its last speed."""
    law = speed_law("thesis-esc-only")
    assert law.step(0.7, Mode.ESC, 0.3) == pytest.approx(0.5 * 0.35)  # u = 0.35: 0.5u here
    assert speed_law("thesis-deployed").step(0.7, Mode.ESC, 0.3) == pytest.approx(0.35)
    law = speed_law("thesis-esc-only")
    v = law.step(1.6, Mode.ESC, 0.3)  # u = 0.8: 0.2u
    assert v == pytest.approx(0.16)
    assert law.step(5.0, Mode.ESC, 0.3) == v  # u = 0.75 + 0.99 + 0.68 >= 1.2: speed held


def test_both_robot_speed_nodes_keep_the_protection_speed():
    """After protection both robot nodes hold the protection speed while |u| >= 1.2: they keep
    e_prev through protection, and no branch sets a speed beyond 1.2 (each node's twist.py)."""
    from models.speed_controller import CarrierCommand
    for controller in ("thesis-esc-only", "thesis-deployed"):
        cmd = CarrierCommand(controller)
        outs = [cmd.step(5.2, 1.2, Mode.PROTECT, 0.2, False, 0.0, 0.1)[0] for _ in range(3)]
        assert outs == [0.2, 0.2, 0.2]  # protection drives every scan
        outs = [cmd.step(5.2, 1.2, Mode.ESC, 0.0, False, 0.0, 0.1)[0] for _ in range(3)]
        assert outs[-1] == 0.2  # u = 0.15 * 4 + 0.15 * 8 + 0 = 1.8: no branch


def test_the_free_timer_reading_runs_the_law_at_3_hz():
    from models.speed_controller import DeployedLawParams
    law = DeployedSpeedLaw(DeployedLawParams(scans_per_message=None))
    due = [law.due(1.0, 0.1) for _ in range(6)]
    assert due == [False, False, True, False, False, True]


def test_pid_design_meets_margins_recorded_here():
    """Designed with python-control on the carrier model: PM 66.4 deg, GM 12.2 dB, <= 1 % OS."""
    p = PIDParams()
    m = loop_margins(p)
    assert m.phase_margin_deg == pytest.approx(66.4, abs=0.5)
    assert m.gain_margin_db == pytest.approx(12.15, abs=0.2)
    assert m.phase_margin_deg >= 60 and m.gain_margin_db >= 10
    d = design_pid()
    assert (d.kp, d.ki, d.kd) == pytest.approx((p.kp, p.ki, p.kd))
    t, y = __import__("control").step_response(closed_loop(p), T=np.arange(0, 20, 0.1))
    assert y[-1] == pytest.approx(1.0, abs=0.02)
    assert y.max() <= 1.01  # the optimum may sit 0.1 m under the protection limit


def test_pid_saturates_and_does_not_wind_up():
    pid = DiscretePID(PIDParams())
    for _ in range(200):
        v = pid.step(5.0)
    assert v == 1.2
    assert abs(PIDParams().ki * pid.integral) < 1.2 + PIDParams().kp * 5  # bounded integral
    recovered = [pid.step(-0.2) for _ in range(20)]
    assert recovered[-1] < 0  # reverses promptly once the error changes sign


def test_carrier_kinematics_speed_limits_and_motor_lag():
    M = wheel_matrix(CarrierParams().arm_m)
    assert np.linalg.matrix_rank(M) == 3
    assert np.allclose(OmniCarrier()._Minv, np.linalg.pinv(M), rtol=0, atol=1e-15)
    for command in ((0.7, 0.0, 0.0), (0.0, -0.4, 0.0), (0.3, 0.2, 0.0)):  # no turn: none
        c = OmniCarrier(x=7.0)
        for _ in range(50):
            c.step(*command, dt=0.1)
        assert c.heading == 0.0 and c.twist[2] == 0.0, command
    c = OmniCarrier()
    c.step(0.5, 0.0, 0.0, dt=CarrierParams().motor_tau_s[0])
    assert c.twist[0] == pytest.approx(0.5 * (1 - math.exp(-1)), rel=0.02)  # first-order lag
    c = OmniCarrier()
    c.step(3.0, 0.0, 0.0, dt=5.0)
    assert c.twist[0] == pytest.approx(1.2, rel=1e-3)  # linear limit
    assert c.y == pytest.approx(0.0, abs=1e-9) and c.heading == pytest.approx(0.0, abs=1e-12)
    c = OmniCarrier()
    c.step(0.0, 0.0, 10.0, dt=5.0)
    assert c.twist[2] == pytest.approx(5.3, rel=1e-3)  # angular limit


def test_carrier_sub_steps_make_it_rate_independent():
    a, b = OmniCarrier(), OmniCarrier()
    for _ in range(10):
        a.step(0.3, 0.1, 0.2, 0.1)
    b.step(0.3, 0.1, 0.2, 1.0)
    np.testing.assert_allclose((a.x, a.y, a.heading), (b.x, b.y, b.heading), rtol=1e-9)
