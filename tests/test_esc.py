import math

import numpy as np
import pytest

from models.dither import DitherAmplitude, DitherParams
from models.esc import NewtonESC, NewtonESCParams, PerturbationESC, PerturbationESCParams


def quadratic(H, R_star, J0=0.0):
    return lambda R: J0 + 0.5 * H * (R - R_star) ** 2


def test_esc_converges_at_the_averaging_rate_of_eq_2_27():
    """d(theta~)/dt = k a^2 J'' / 2 theta~ (thesis Eq. 2.27), measured within 20 %."""
    H, a, R_star = 10.0, 0.2, 2.0
    p = PerturbationESCParams(gain=0.005, omega=0.5, update_period=0.05, J_abn=1e9, J_stab=-1e9,
                              dither=DitherParams(a0=a, decay_rate=0.0, a_min=a),
                              r_min=0.0, r_max=10.0)
    esc = PerturbationESC(p, R0=3.0)
    J = quadratic(H, R_star, J0=0.0)
    period = round(2 * math.pi / p.omega / p.update_period)
    errors = []
    for _ in range(period * 20):
        esc.update(J(esc.R_ref))
        errors.append(esc.R_hat - R_star)
    per_period = np.abs(np.array(errors[: period * 20]).reshape(20, period).mean(axis=1))
    t = (np.arange(20) + 0.5) * period * p.update_period
    measured = -np.polyfit(t, np.log(per_period), 1)[0]
    predicted = p.continuous_gain * a**2 * H / 2
    assert measured == pytest.approx(predicted, rel=0.2)


@pytest.mark.parametrize("make", [
    lambda: PerturbationESC(PerturbationESCParams(gain=0.2)),
    lambda: NewtonESC(NewtonESCParams()),
])
def test_esc_never_leaves_the_range_limits(make):
    esc = make()
    rng = np.random.default_rng(0)
    esc.reset(4.6)
    for _ in range(3000):  # a cost that keeps falling with R pushes against R_max
        R = esc.R_ref
        esc.update(100.0 - 30.0 * R + rng.normal(0, 2.0), R + rng.normal(0, 0.01))
        p = esc.params  # 4.7 m (thesis 4.3.2), 4.8 m for the Newton ESC (the robot's limit)
        assert p.r_min <= esc.R_hat <= p.r_max and p.r_min <= esc.R_ref <= p.r_max
    assert esc.params.r_max in (4.7, 4.8)


def test_esc_without_projection_leaves_the_range_limits():
    """The robot's code never clips R_hat or R_ref; the thesis text's projection does."""
    for project, expected in ((False, 6.0), (True, 4.7)):
        esc = PerturbationESC(PerturbationESCParams(project=project), R0=6.0)
        assert esc.R_hat == esc.R_ref == expected
    esc = PerturbationESC(PerturbationESCParams(project=False), R0=1.0)
    esc.update(0.0)
    esc.update(1e4)  # sin(0.25) > 0: R_hat -= 0.01 * 1e4 * 0.2 * 0.247
    assert esc.R_hat == pytest.approx(1.0 - 20.0 * math.sin(0.25))


def test_dither_reset_and_decay_counts():
    d = DitherAmplitude(DitherParams(a0=0.2, decay_rate=0.07, a_min=0.01, n_abnormal=5,
                                     n_stable=3))
    for _ in range(2):
        assert d.update(False, True, 0.5) == 0.2  # two stable samples: not yet decaying
    a = d.update(False, True, 0.5)
    assert a == pytest.approx(0.2 * math.exp(-0.07 * 0.5))
    for _ in range(400):
        a = d.update(False, True, 0.5)
    assert a == 0.01  # floor a_min
    for _ in range(4):
        assert d.update(True, False, 0.5) == 0.01
    assert d.update(True, False, 0.5) == 0.2 and d.tau == 0.0  # the 5th abnormal sample resets


def test_robot_dither_counters():
    """The robot's controllers.py: J between J_stab and J_abn clears neither count, the decay
    clock runs on every update, and an ESC re-initialization only zeroes that clock."""
    d = DitherAmplitude(DitherParams(robot_counters=True))
    for stable in (True, True, False, True):  # the in-between sample does not break the count
        a = d.update(False, stable, 0.5)
    assert a == pytest.approx(0.2 * math.exp(-0.07 * 1.5))  # clock: 3 updates before this one
    for _ in range(3):
        a = d.update(False, False, 0.5)  # in between: the decay goes on
    assert a == pytest.approx(0.2 * math.exp(-0.07 * 3.0)) and d.tau == pytest.approx(3.5)
    d.update(True, False, 0.5)  # an abnormal sample clears the stable count: a holds
    assert d.update(False, False, 0.5) == a and d.tau == pytest.approx(4.5)
    d.restart()
    assert d.tau == 0.0 and d.a < 0.2  # the amplitude is kept
    for abnormal in (True, True, False, True):  # with the one above: 4 abnormal, 1 between
        assert d.update(abnormal, False, 0.5) < 0.2
    assert d.update(True, False, 0.5) == 0.2 and d.resets == 1  # the 5th resets
    assert d.update(True, False, 0.5) == 0.2 and d.resets == 2  # and every further one


@pytest.mark.parametrize("H", [20.0, 60.0, 350.0])
def test_newton_esc_converges_regardless_of_curvature(H):
    """Curvature over 1.2 decades, one tuning: within 0.1 m in 20 s, from 1.1 m away."""
    rng = np.random.default_rng(1)
    esc = NewtonESC(NewtonESCParams(), R0=3.5)
    J = quadratic(H, 2.4)
    R, history = esc.R_ref, []
    for _ in range(400):  # 40 s of scans; the measured range lags the reference
        R += 0.5 * (esc.R_ref - R)
        esc.update(J(R) + rng.normal(0, 0.1), R + rng.normal(0, 0.005))
        history.append(esc.R_hat)
    assert np.max(np.abs(np.array(history[200:]) - 2.4)) < 0.1



def _small_dither_esc(R0: float) -> NewtonESC:
    """The improved ESC held at its smallest dither, 0.02 m, as once converged."""
    return NewtonESC(NewtonESCParams(dither=DitherParams(a0=0.02, a_min=0.02, decay_rate=0.25,
                                                         n_abnormal=4, n_stable=5)), R0=R0)


def test_newton_esc_noise_made_slopes_do_not_carry_it_out_of_the_goal():
    """A quantized, skewed scan cost near the optimum (a beam lost on a quarter of the scans,
    as at OD 0.6) at the smallest dither: its barely significant slopes may take R_hat about a
    dither amplitude beyond the ranges seen, so R stays within 0.1 m of the optimum nearly
    always (a fixed 0.1 m margin let it out for 44 % and 24 % of the time at seeds 2 and 4)."""
    out = []
    for seed in range(5):
        esc, rng = _small_dither_esc(2.33), np.random.default_rng(seed)
        R = esc.R_ref
        for k in range(3000):
            R += 0.3 * (esc.R_ref - R)  # the carrier follows
            J = 35.0 * (R - 2.33) ** 2 + (rng.random() < 0.25) + rng.normal(0.0, 0.2)
            esc.update(J, R + rng.normal(0.0, 0.003))
            out.append(k >= 200 and abs(R - 2.33) > 0.1)
    assert np.mean(out) < 0.01


def test_newton_esc_clear_slopes_still_reach_beyond_the_window():
    """A slope far above its noise (an environment change) is trusted farther: R_hat leaves
    the ranges seen (held put here) by more than the old fixed 0.1 m."""
    esc, rng = _small_dither_esc(2.32), np.random.default_rng(3)
    seen = 2.32 + 0.02 * np.sin(np.arange(100))
    for R in seen:
        esc.update(-2000.0 * (R - 2.32) + rng.normal(0.0, 1.0), R)
    assert esc.R_hat > seen.max() + 0.1


def test_newton_esc_anchor_is_read_at_r_hat_not_where_the_dither_took_the_scans():
    """Under mismatch the map's optimum depends on the range each scan was taken at; the
    anchor the ESC relaxes to is that dependence's value at R_hat (the local line's
    intercept), not the mean over a window that holds more of one side of the dither."""
    esc = NewtonESC(NewtonESCParams(), R0=4.5)
    n = esc.params.window
    R = 4.5 + 0.04 * np.sin(0.1 * np.arange(n))  # 4 rad: mostly above R_hat
    esc._R[:], esc._anchors[:], esc._n = R, 4.6 - 6.0 * (R - 4.5), n
    assert abs(float(esc._anchors.mean()) - 4.6) > 0.05  # the raw window mean is off
    assert esc._anchor_here() == pytest.approx(4.6)
    esc._R[0], esc._anchors[0] = 3.0, 9.0  # a scan far from R_hat (the approach) stays out
    assert esc._anchor_here() == pytest.approx(4.6)


def test_esc_only_stops_and_restarts_when_r_ref_leaves_the_window():
    """The robot's ESC-only speed node: R_ref <= -2 m stops the carrier (mode 2, v = 0);
    R_ref >= 6 m stops it too, and the ESC then starts again from R_hat = 2 m."""
    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset
    from models.supervisor import Mode

    esc = ModelGuidedESC(esc_preset("esc-only"))
    starts, reset = [], esc.esc.reset
    esc.esc.reset = lambda R0: (starts.append((len(outs), R0)), reset(R0))[1]
    near = ScanFeatures(R=0.8, I=1690.0, beta=0.8**2 * 1690.0, PN=20, FOV=0.11, valid=True)
    calm = ScanFeatures(R=2.0, I=400.0, beta=4 * 400.0, PN=20, FOV=0.7, valid=True)
    # J = 0 for the dither's first half period (sin > 0), then J = 0.005 (1690 - 400)^2 > 8000
    # while sin < 0 pushes R_hat up, and again down after the restart
    outs = []
    for i in range(200):
        out = esc.step(calm if i < 63 else near, 1, 0.1)
        if i % 3 == 2:  # a cost message
            outs.append(out)
    assert outs[0].R_ref == pytest.approx(2.0, abs=0.2) and outs[0].mode == Mode.ESC
    for o in outs:
        outside = o.R_ref <= -2.0 or o.R_ref >= 6.0
        assert (o.mode == Mode.PROTECT) == outside and (not outside or o.v_protect == 0.0)
    low = [i for i, o in enumerate(outs[:-1]) if o.R_ref <= -2.0]
    high = [i for i, o in enumerate(outs[:-1]) if o.R_ref >= 6.0]
    assert low and high, "a cost of 8000 must throw R_ref out of the window both ways"
    # the next message sets R_hat = 2, then runs its update (controllers.py lines 104-109)
    assert starts[0] == (0, 2.0) and all(R0 == 2.0 for _, R0 in starts)
    assert {k - 1 for k, _ in starts[1:]} == set(high)  # a stop only after a low one


def test_deployed_dither_runs_on_the_run_clock():
    """The robot's sin(w t) ran on the ROS clock: the dither's phase is the run's time plus
    ``dither_phase``, so a phase of 2 pi changes nothing and a phase of pi flips the dither."""
    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset

    f = ScanFeatures(R=2.0, I=400.0, beta=4 * 400.0, PN=20, FOV=0.7, valid=True)

    def run(phase):
        esc = ModelGuidedESC(esc_preset("esc-only", dither_phase=phase))
        return [esc.step(f, 1, 0.1) for _ in range(80)][2:]  # from the first cost message

    base, full_turn, half_turn = run(0.3), run(0.3 + 2 * math.pi), run(0.3 + math.pi)
    for a, b, c in zip(base, full_turn, half_turn, strict=True):
        assert a.R_ref == pytest.approx(b.R_ref)
        assert a.R_ref - a.R_hat == pytest.approx(-(c.R_ref - c.R_hat), abs=1e-12)
    assert max(abs(o.R_ref - o.R_hat) for o in base) > 0.15  # the dither is there


def test_the_run_clock_goes_on_through_a_restart():
    """esc-only restarts its ESC from 2 m when R_ref >= 6 m; the dither's time is the run's
    time, so it goes on by one cost message (3 scans, 0.3 s) per update instead of starting
    again."""
    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset

    esc = ModelGuidedESC(esc_preset("esc-only", dither_phase=0.7))
    times, update = [], esc.esc.update
    esc.esc.update = lambda J, R, t=None: (times.append(t), update(J, R, t=t))[1]
    near = ScanFeatures(R=0.8, I=1690.0, beta=0.8**2 * 1690.0, PN=20, FOV=0.11, valid=True)
    calm = ScanFeatures(R=2.0, I=400.0, beta=4 * 400.0, PN=20, FOV=0.7, valid=True)
    outs = [esc.step(calm if i < 63 else near, 1, 0.1) for i in range(200)]
    assert any(o.R_ref >= 6.0 for o in outs), "no restart happened"
    assert times[0] >= 0.7 / 0.5
    assert np.allclose(np.diff(times), 0.3)


def test_robot_counters_keep_the_amplitude_on_re_initialization_and_count_in_look_up():
    p = PerturbationESCParams(dither=DitherParams(robot_counters=True))
    esc = PerturbationESC(p, R0=2.0)
    esc.dither.a = 0.05
    esc.reset(3.0)
    assert esc.dither.a == 0.05 and esc.dither.tau == 0.0

    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset
    from models.supervisor import Mode
    mg = ModelGuidedESC(esc_preset("thesis-deployed"))
    near = ScanFeatures(R=0.8, I=1690.0, beta=0.8**2 * 1690.0, PN=20, FOV=0.11, valid=True)
    outs = [mg.step(near, 1, 0.1) for _ in range(30)]  # far from the 4.7 m table value
    assert all(o.mode == Mode.LOOKUP for o in outs)
    assert mg.esc.dither.n_abn >= 5  # one count per 0.5 s of J > J_abn, in look-up too


def test_the_robots_esc_acts_once_per_cost_message_on_its_block_median():
    """pred.py publishes the median of each block of 3 valid scans; controllers.py runs one ESC
    update per message, and its decay clock advances 0.5 per call, not per 0.5 s."""
    from models.features import NO_RETURN, ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset

    mg = ModelGuidedESC(esc_preset("no-lookup"))
    calls = []
    update = mg.esc.update
    mg.esc.update = lambda J, R, t=None: (calls.append(J), update(J, R, t=t))[1]
    scans = []
    for k in range(30):
        I = 400.0 + 10.0 * (k % 3)  # costs 0, 0.5, 2 (minus FOV) in each block
        scans.append(ScanFeatures(R=2.0, I=I, beta=4 * I, PN=20, FOV=0.7, valid=True))
        if k % 4 == 3:
            scans.append(NO_RETURN)  # a scan with no return is no cost sample
    for f in scans:
        mg.step(f, 1, 0.1)
    assert len(calls) == 30 // 3  # one per block of 3 valid scans
    assert all(J == pytest.approx(0.005 * 10.0**2 - 0.7) for J in calls)  # each block's median
    assert mg.esc.dither.tau == pytest.approx(0.5 * len(calls))


def test_experiment_2s_lateral_motion_follows_the_robots_cost_counters():
    """twist.py: in ESC mode 3 cost messages below 30 in a row start the lateral motion, 3
    above 40 stop it; protection stops it until the next message finds the go count at 3."""
    from models.model_guided import LateralHold, LateralHoldParams
    from models.supervisor import Mode

    hold = LateralHold(LateralHoldParams())

    def messages(J, n, mode=Mode.ESC):
        return [hold.step(J, mode, False, 0.1, message=True) for _ in range(n)]

    assert messages(10.0, 5, Mode.LOOKUP) == [True] * 5  # counts only in ESC mode
    assert messages(10.0, 3) == [True, True, False]
    assert messages(35.0, 4) == [False] * 4  # between 30 and 40 clears neither count
    assert messages(50.0, 3) == [False, False, True]
    assert messages(10.0, 3) == [True, True, False]
    assert hold.step(10.0, Mode.PROTECT, False, 0.1, message=False) is True
    assert messages(10.0, 1) == [False]  # the go count is still at 3 or more
    assert hold.step(10.0, Mode.ESC, True, 0.1, message=False) is True  # reached the look-up
