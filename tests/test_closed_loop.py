import numpy as np
import pytest

from models.closed_loop import ClosedLoop, Event, LoopConfig
from models.cost import cost_preset
from models.optimum import true_optimum
from models.run_metrics import final_window


def test_improved_at_od_1_9_ends_within_0_15_m_of_the_true_optimum():
    cfg = LoopConfig(od=1.9, target="wooden_door", method="improved", duration_s=200.0, seed=3)
    res = ClosedLoop(cfg).run()
    opt = true_optimum(cfg.environment(target_x=ClosedLoop.TARGET_X), cost_preset(cfg.cost))
    final = final_window(res["R"][res["valid"] > 0]).mean()
    assert abs(final - opt.R) <= 0.15, (final, opt.R)


def test_deployed_at_od_1_9_ends_in_its_switch_band_where_its_phase_leaves_it():
    """The deployed ESC starts within delta0 = 0.4 m of its table value (1.56 m for EI4) and
    its dither then decays with J < J_stab, so it ends in that band, short of the optimum
    from 3 m, where the dither's phase leaves it (the robot's Table 5.9 FOV of 0.6 m^2 at 20
    points puts its final range near 1.85 m)."""
    finals = []
    for phase in (0.0, 2.0, 4.0):
        cfg = LoopConfig(od=1.9, target="wooden_door", duration_s=200.0, seed=3,
                         dither_phase=phase)
        res = ClosedLoop(cfg).run()
        finals.append(final_window(res["R"][res["valid"] > 0]).mean())
    assert all(1.56 < f <= 1.56 + 0.4 + 0.05 for f in finals), finals
    assert max(finals) - min(finals) > 0.05, finals  # the phase matters


def test_true_optimum_is_the_dense_minimum():
    cfg = LoopConfig(od=1.9)
    env, cost = cfg.environment(target_x=10.0), cost_preset("deployed")
    opt = true_optimum(env, cost)
    assert 1.45 < opt.R < 1.7  # the deployed cost's optimum near Table 5.4's 1.56 m
    coarse = true_optimum(env, cost, step_m=0.02)
    assert coarse.J >= opt.J - 1e-9


def test_same_seed_same_run_and_different_seed_differs():
    cfg = LoopConfig(duration_s=20.0, seed=5)
    a, b = ClosedLoop(cfg).run(), ClosedLoop(cfg).run()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    c = ClosedLoop(LoopConfig(duration_s=20.0, seed=6)).run()
    assert not np.array_equal(a["R"], c["R"])


def test_a_target_out_of_range_is_approached_without_crashing():
    """Our supervisors approach a target they cannot see; the robot's nodes publish nothing
    without a return (prc_pub.cpp line 51), so its carrier never moves (twist.py starts from a
    zero Twist and re-sends it)."""
    cfg = LoopConfig(od=0.6, start_range_m=6.0, duration_s=40.0, seed=1, method="algorithm1")
    res = ClosedLoop(cfg).run()
    assert res["valid"][0] == 0 and res["mode"][0] == 2  # protection
    assert res["valid"][-50:].all()  # the carrier came back into range
    assert all(np.isfinite(v).all() for v in res.values())
    robot = ClosedLoop(LoopConfig(od=0.6, start_range_m=6.0, duration_s=10.0, seed=1)).run()
    assert not robot["valid"].any() and np.all(robot["v_x"] == 0.0)
    assert all(np.isfinite(v).all() for v in robot.values())


def test_an_od_too_high_to_see_anything_keeps_the_loop_alive():
    """Ours protect, blind; the robot's carrier goes on with its last command."""
    events = (Event(t=10.0, od=6.0),)
    res = ClosedLoop(LoopConfig(od=1.9, start_range_m=2.0, duration_s=30.0, seed=1,
                                events=events, method="algorithm1")).run()
    after = res["time"] > 11.0
    assert not res["valid"][after].any()
    assert (res["mode"][after] == 2).all()
    assert all(np.isfinite(v).all() for v in res.values())
    robot = ClosedLoop(LoopConfig(od=1.9, start_range_m=2.0, duration_s=20.0, seed=1,
                                  events=events)).run()
    blind = robot["time"] > 10.1
    assert not robot["valid"][blind].any()
    assert len(set(robot["v_x"][blind])) == 1 and len(set(robot["mode"][blind])) == 1
    assert all(np.isfinite(v).all() for v in robot.values())


def test_the_two_esc_only_readings_neither_uses_the_look_up():
    """esc-only (the robot's ESC_only code): constant dither a0 = 0.2 and the ESC started at
    R_hat = 2 m. no-lookup (thesis-facts' reading): the deployed dither, which decays once
    J < J_stab."""
    runs = {m: ClosedLoop(LoopConfig(od=0.6, start_range_m=3.0, duration_s=60.0, method=m,
                                     seed=2)).run() for m in ("esc-only", "no-lookup")}
    for d in runs.values():
        assert np.all(d["mode"][2:] != 0)  # never in look-up mode from the first message
    assert np.all(runs["esc-only"]["a"] == pytest.approx(0.2))
    # the ESC starts at R_hat = 2 m (plus its first update and dither), or at the measured 3 m
    assert runs["esc-only"]["R_ref"][2] == pytest.approx(2.0, abs=0.2)
    assert runs["no-lookup"]["R_ref"][2] == pytest.approx(runs["no-lookup"]["R"][2], abs=0.2)
    assert runs["no-lookup"]["a"][-1] < 0.05  # decayed: the cost sat below J_stab = 30
    # a dither that never freezes keeps moving the carrier: far more travel than no-lookup
    travel = {m: np.abs(np.diff(d["x"])).sum() for m, d in runs.items()}
    assert travel["esc-only"] > 3 * travel["no-lookup"]


def test_esc_only_protects_beyond_5_m_keeps_its_esc_running_and_uses_its_own_speed_node():
    """The robot's ESC-only nodes: protection only beyond 5 m (the deployed loop: 4.8 m), the
    ESC integrating while protection drives (as the robot's deployed ESC node does too; the
    thesis text's Algorithm 1 pauses it), and the ESC-only speed law by default."""
    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset
    from models.speed_controller import _ESC_ONLY_SCHEDULE

    def run(method, start):
        return ClosedLoop(LoopConfig(od=0.0, start_range_m=start, duration_s=3.0, seed=1,
                                     method=method))

    assert run("esc-only", 0.0).command.law.params.esc_schedule == _ESC_ONLY_SCHEDULE
    at_4_9 = {m: run(m, 4.9).run() for m in ("esc-only", "no-lookup")}
    assert not (at_4_9["esc-only"]["mode"] == 2).any()
    assert (at_4_9["no-lookup"]["mode"] == 2).any()
    far = ScanFeatures(R=5.2, I=450.0, beta=5.2**2 * 450.0, PN=20, FOV=4.7, valid=True)
    mid = ScanFeatures(R=4.5, I=550.0, beta=4.5**2 * 550.0, PN=20, FOV=3.5, valid=True)
    R_hat = {}
    for method in ("esc-only", "no-lookup", "thesis-deployed", "algorithm1"):
        esc = ModelGuidedESC(esc_preset(method, dither_phase=1.0))
        outs = [esc.step(mid, 1, 0.1) for _ in range(12)]
        assert outs[-1].mode == 1  # the ESC has started (EI1's 4.7 m is near)
        outs = [esc.step(far, 1, 0.1) for _ in range(30)][2:]  # from the first message on
        assert all(o.mode == 2 for o in outs)
        R_hat[method] = {round(o.R_hat, 9) for o in outs}
    assert all(len(R_hat[m]) > 1 for m in ("esc-only", "no-lookup", "thesis-deployed"))
    assert len(R_hat["algorithm1"]) == 1


def test_the_deployed_esc_does_not_project_and_an_r_ref_beyond_6_m_sends_it_back_to_look_up():
    """The robot's controllers.py never clips R_hat; its twist.py stops the carrier on an
    R_ref with |R_ref| >= 6 and sets flag_initial = 0: the look-up drives again."""
    from models.features import ScanFeatures
    from models.model_guided import ModelGuidedESC, esc_preset
    from models.supervisor import Mode

    near = ScanFeatures(R=4.5, I=450.0, beta=4.5**2 * 450.0, PN=20, FOV=3.5, valid=True)
    esc = ModelGuidedESC(esc_preset("thesis-deployed", dither_phase=1.0))
    outs = [esc.step(near, 1, 0.1) for _ in range(6)]  # armed at the 1st message, ESC at the 2nd
    assert [o.mode for o in outs[2::3]] == [Mode.LOOKUP, Mode.ESC]
    esc.esc.R_hat = 5.5
    outs = [esc.step(near, 1, 0.1) for _ in range(3)]
    assert max(o.R_ref for o in outs) > 5.2  # not projected onto 4.7 m
    esc.esc.R_hat = 6.5
    out = next(o for o in (esc.step(near, 1, 0.1) for _ in range(6)) if o.mode != Mode.ESC)
    assert out.mode == Mode.PROTECT and out.v_protect == 0.0  # stop
    mid = ScanFeatures(R=3.5, I=550.0, beta=3.5**2 * 550.0, PN=20, FOV=2.1, valid=True)
    again = [esc.step(mid, 1, 0.1) for _ in range(3)][-1]  # the next message
    assert again.mode == Mode.LOOKUP and again.R_ref == 4.7  # EI1's look-up value


def test_every_method_runs_the_robots_classifier_and_ours_is_the_named_alternative():
    from models.ei_classifier import THESIS_WEIGHTS, MLPWeights

    thesis = MLPWeights.load(THESIS_WEIGHTS).W1
    for method in ("thesis-deployed", "esc-only", "algorithm1", "improved"):
        assert np.array_equal(ClosedLoop(LoopConfig(method=method)).ei.weights.W1, thesis)
    cfg = LoopConfig(method="improved", ei_weights="lidar-esc")
    assert not np.array_equal(ClosedLoop(cfg).ei.weights.W1, thesis)
