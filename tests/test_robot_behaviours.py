"""The author's robot code, behaviour by behaviour, where it is not a constant: each test cites
the file and line of YouyingHua/Master_Project (the repository thesis Appendix B names) that
it holds the `thesis-deployed` and `esc-only` presets to."""

import pytest

from models.ei_classifier import MLPWeights, VotingEI, majority
from models.features import NO_RETURN, ScanFeatures
from models.model_guided import ModelGuidedESC, esc_preset
from models.speed_controller import CarrierCommand, DeployedSpeedLaw, speed_law
from models.supervisor import Mode, Supervisor, SupervisorParams


def scan(R: float, I: float = 450.0) -> ScanFeatures:
    return ScanFeatures(R=R, I=I, beta=R * R * I, PN=20.0, FOV=R * R * 20 * 3.14 / 360,
                        valid=True)


@pytest.mark.parametrize("controller", ["thesis-deployed", "thesis-esc-only"])
def test_beyond_1_2_the_esc_mode_speed_law_keeps_the_last_speed(controller):
    """Model-guided ESC/src/twist.py lines 127-137 (ESC_only/twist.py lines 116-126): the ESC
    branch's schedule ends at |u| < 1.2 with no else, so twist.linear.x keeps its value."""
    law = speed_law(controller)
    v = law.step(0.1, Mode.ESC)  # u = 0.05: 2u
    assert v == pytest.approx(0.1)
    assert law.step(3.0, Mode.ESC) == v  # u = 0.45 + 0.465 + 0.58 = 1.495: no branch
    assert law.step(-3.0, Mode.ESC) == v  # u = -0.45 + 0 - 1.2 = -1.65: still none
    assert law.step(3.0, Mode.LOOKUP) == pytest.approx(0.1 * (0.45 + 0 + 1.2))  # else: 0.1u


def test_the_robot_keeps_its_error_history_through_protection():
    """twist.py lines 100-101: err_last = err; err = range - Rd run first in every callback_Rd,
    protection included (lines 105-110), so the first law after protection differences
    against the last protection message's error."""
    cmd = CarrierCommand("thesis-deployed")
    for _ in range(6):  # two R_d messages under protection at R = 4.9, R_ref = 4.7
        cmd.step(4.9, 4.7, Mode.PROTECT, 0.2, True, 0.0, 0.1)
    assert cmd.law.e_prev == pytest.approx(0.2)
    outs = [cmd.step(4.6, 4.7, Mode.ESC, 0.0, True, 0.0, 0.1)[0] for _ in range(3)]
    u = 0.15 * -0.1 + 0.15 * (-0.1 + 0.2) + 0.2 * (-0.1 - 0.2)  # -0.06 (from rest: -0.05)
    assert outs == [0.2, 0.2, pytest.approx(2 * u)]  # held, then |u| < 0.15: 2u


def test_the_speed_law_runs_once_per_rd_message_every_third_return():
    """pred.py line 42 publishes after every 3rd costpara, which prc_pub.cpp (line 51) sends
    only for a scan with a return; controllers.py line 112 answers each with one R_d, and
    twist.py's callback_Rd (line 98) is where the law runs. A free 0.3 s timer would run
    at the 3rd scan whatever the returns."""
    cmd = CarrierCommand("thesis-deployed")
    Rs = [2.0, 0.0, 2.0, 0.0, 0.0, 2.0, 2.0, 2.0, 2.0]  # 0: a scan with no return
    outs = [cmd.step(R, 1.0, Mode.ESC, 0.0, True, 0.0, 0.1)[0] for R in Rs]
    # messages at the 3rd and the 6th return (scans 6 and 9); u = 0.15 + 0.15 + 0.2 = 0.5
    assert outs[:5] == [0.0] * 5 and outs[5] == pytest.approx(0.25) == outs[7]
    assert outs[8] != outs[7]


def test_the_robots_supervisor_decides_once_per_message():
    """twist.py callback_Rd (lines 105-110): protection is checked on each R_d message, with
    the range of the last costpara (callback1, lines 50-52); between messages nothing changes."""
    mg = ModelGuidedESC(esc_preset("thesis-deployed", dither_phase=1.0))
    outs = [mg.step(scan(5.0), 1, 0.1) for _ in range(3)]
    assert [o.mode for o in outs] == [Mode.LOOKUP, Mode.LOOKUP, Mode.PROTECT]
    outs = [mg.step(scan(4.0), 1, 0.1) for _ in range(3)]
    assert [o.mode for o in outs] == [Mode.PROTECT, Mode.PROTECT, Mode.LOOKUP]


def test_a_scan_with_no_return_changes_nothing_and_the_last_command_goes_on():
    """prc_pub.cpp line 51: no costpara without a return, so no cost, no EI, no R_d follows;
    twist.py lines 158-160 re-send the last twist at 3 Hz. No blind approach, no dead
    reckoning (ours: SupervisorParams.blind_start_m)."""
    mg = ModelGuidedESC(esc_preset("thesis-deployed", dither_phase=1.0))
    cmd = CarrierCommand("thesis-deployed")
    for _ in range(3):  # look-up toward EI1's 4.7 m from 3 m
        out = mg.step(scan(3.0), 1, 0.1)
        v = cmd.step(3.0, out.R_ref, out.mode, out.v_protect, out.hold_lateral, 0.0, 0.1)
    assert out.mode == Mode.LOOKUP and v[0] < 0
    for _ in range(50):
        held = mg.step(NO_RETURN, 1, 0.1)
        assert held == out
        assert cmd.step(0.0, held.R_ref, held.mode, held.v_protect, held.hold_lateral, 0.0,
                        0.1) == v
    eo = ModelGuidedESC(esc_preset("esc-only", dither_phase=1.0))
    assert all(eo.step(NO_RETURN, 0, 0.1).mode == Mode.LOOKUP for _ in range(30))  # waits


def test_a_three_way_ei_tie_goes_to_the_smallest_label():
    """pred.py line 45: Counter(...).most_common(1)[0][0] under Python 2 (the code's print
    statements, line 7's sklearn.externals): its dict lists small integer labels in ascending
    order and heapq.nlargest(1, ...) keeps the first of equal counts."""
    assert majority([3, 1, 2], tie="smallest") == 1
    assert majority([4, 2, 2], tie="smallest") == 2  # a majority is a majority
    ei = VotingEI(MLPWeights.load(), tie="smallest")
    labels = iter([3, 4, 2])
    ei.weights = type("Stub", (), {"predict_one": lambda self, f: next(labels)})()
    assert [ei.step(scan(2.0)) for _ in range(3)] == [0, 0, 2]
    with pytest.raises(ValueError, match="tie must be"):
        VotingEI(MLPWeights.load(), tie="first")


def test_the_robot_stops_at_the_switch_and_hands_over_at_the_next_message():
    """twist.py lines 111-114: in look-up an error within 0.4 m stops the carrier and sets
    flag_initial = 2; callback2 (lines 79-81) then sends ESC_Re, and controllers.py lines
    104-109 start the ESC at the range measured then."""
    s = Supervisor(SupervisorParams())
    assert s.step(4.0, True, 1).mode == Mode.LOOKUP  # 0.7 m from EI1's 4.7 m
    d = s.step(4.35, True, 1)
    assert d.mode == Mode.LOOKUP and not d.reinit_esc  # armed
    d = s.step(4.4, True, 1)
    assert d.mode == Mode.ESC and d.reinit_esc
    assert DeployedSpeedLaw().step(0.35, Mode.LOOKUP) == 0.0  # the carrier stops


def test_esc_only_starts_at_2_m_or_at_the_measured_range():
    """ESC_only/controllers.py line 104: `self.R = 2#self.range`, in a snapshot that saves to
    data/OD13/ (lines 29-35); `esc-only-measured` runs the commented-out alternative."""
    for method, R_hat0 in (("esc-only", 2.0), ("esc-only-measured", 3.3)):
        mg = ModelGuidedESC(esc_preset(method, dither_phase=0.0))
        outs = [mg.step(scan(3.3, 420.0), 0, 0.1) for _ in range(3)]
        assert outs[-1].mode == Mode.ESC
        assert outs[-1].R_ref == pytest.approx(R_hat0, abs=0.2)  # R_hat0 + a sin(w t)


def test_esc_only_never_starts_experiment_2s_lateral_motion():
    """ESC_only/twist.py lines 53-65: its callback_J, which starts and stops the lateral motion
    in the deployed node, is commented out."""
    from models.model_guided import LateralHold

    for method, moves in (("esc-only", False), ("thesis-deployed", True)):
        hold = LateralHold(esc_preset(method).lateral)
        held = [hold.step(5.0, Mode.ESC, False, 0.1, message=True) for _ in range(5)]
        assert held[-1] is not moves
