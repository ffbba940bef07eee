"""Model-guided ESC: the cost, the ESC and the switching supervisor as one component.

This is what the ``ModelGuidedESC`` FMU wraps. Per scan it computes J from the features
(thesis Eq. 3.2), takes the median of the last few valid costs (thesis-facts: 3), lets the
supervisor choose the mode, and updates the ESC at its own period while in ESC mode (and, for
the robot's ESC-only code, while protection drives the carrier).
"""

from __future__ import annotations

import functools
import math
import statistics
from collections import deque
from dataclasses import dataclass, field, replace

from models.cost import Cost, cost_preset
from models.dither import DitherParams
from models.esc import NewtonESC, NewtonESCParams, PerturbationESC, PerturbationESCParams
from models.features import ScanFeatures
from models.offline import OptimumMap, optimum_map
from models.optimum_maps import committed_map
from models.rate import Every
from models.stateful import Stateful
from models.supervisor import ALGORITHM_1, Decision, Mode, Supervisor, SupervisorParams


@dataclass(frozen=True)
class LateralHoldParams:
    """Experiment II's lateral motion as the robot's speed node ran it (its twist.py, callback_J):
    in ESC mode each cost message (every 3 scans) counts J < J_go or J > J_stop; 3 in a row of
    the first start the lateral motion, 3 of the second stop it. Protection, and the switch from
    look-up to ESC, stop it too, until the next cost message that finds the go count at 3."""

    J_go: float = 30.0
    J_stop: float = 40.0
    n: int = 3
    period: float = 0.3  # s: one cost message per 3 scans at 10 Hz (thesis-facts)


class LateralHold(Stateful):
    """True while Experiment II's lateral motion must wait."""

    def __init__(self, params: LateralHoldParams) -> None:
        self.params = params
        self.hold = True
        self.n_go = self.n_stop = 0
        self.rate = Every(params.period)

    def step(self, J: float, mode: Mode, switched_to_esc: bool, dt: float,
             message: bool | None = None) -> bool:
        """``message``: a cost message arrived this scan (None: one every ``period``)."""
        p = self.params
        if mode == Mode.PROTECT or switched_to_esc:
            self.hold = True
        arrived = self.rate.tick(dt) if message is None else message
        if arrived and mode == Mode.ESC:
            if J < p.J_go:
                self.n_go, self.n_stop = self.n_go + 1, 0
            elif J > p.J_stop:
                self.n_go, self.n_stop = 0, self.n_stop + 1
            if self.n_go >= p.n:
                self.hold = False
            elif self.n_stop >= p.n:
                self.hold = True
        return self.hold


@dataclass(frozen=True)
class ModelGuidedParams:
    esc: PerturbationESCParams | NewtonESCParams = field(default_factory=PerturbationESCParams)
    supervisor: SupervisorParams = field(default_factory=SupervisorParams)
    cost_median: int = 3
    # The robot's cost messages (its pred.py): the median of each block of this many valid
    # scans, published once per block; the ESC, its dither counters and the lateral counters
    # act on each message (controllers.py, twist.py). None: a running median every scan and
    # the ESC every update_period.
    cost_message_scans: int | None = None
    # Where a re-initialized ESC starts: 'measured' R (thesis-facts), the look-up 'table' value
    # (the model's estimate; the carrier is still on its way there) or 'fixed' at esc_start_m.
    esc_start: str = "measured"
    esc_start_m: float = 2.0
    # The robot decides once per cost message: its twist.py chooses the controller on each
    # pred.py message (callback2) and checks protection and the look-up's hand-over on each R_d
    # message that follows (callback_Rd); between messages, and on a scan with no return (for
    # which prc_pub.cpp publishes nothing), nothing changes. False: the supervisor every scan.
    on_message: bool = False
    # The robot's ESC-only speed node: an R_ref at or below ref_window[0] stops the carrier, and
    # one at or above ref_window[1] stops it and restarts the ESC. None: no such check.
    ref_window: tuple[float, float] | None = None
    # The ESC also runs while protection drives the carrier (the robot's ESC node never pauses).
    esc_in_protection: bool = False
    # The dither's time is the run's time plus dither_phase / omega, never reset, like the
    # robot's sin(w t) on the ROS clock. False: it restarts at 0 with each ESC re-initialization.
    wall_clock_dither: bool = False
    dither_phase: float = 0.0  # rad
    # Look-up from a continuous OD estimate of each scan (OptimumMap) instead of the EI table.
    model_lookup: bool = False
    od_smoothing: float = 0.05  # EWMA weight of one scan's OD estimate
    lateral: LateralHoldParams = field(default_factory=LateralHoldParams)


# The robot's ESC runs once per cost message, every 3 scans at 10 Hz (Appendix A), 0.3 s; its
# decay clock still advances 0.5 per call (controllers.py: delta_t = delta_t + 0.5), and it
# does not project R_hat onto [R_min, R_max] (controllers.py).
_ROBOT_ESC = PerturbationESCParams(update_period=0.3, decay_clock_step=0.5,
                                   dither=DitherParams(robot_counters=True), project=False)
# The robot's deployed speed node (its twist.py, callback_Rd): in ESC mode an R_ref <= 0 stops
# the carrier and one with |R_ref| >= 6 stops it and sends the loop back to its look-up; the ESC
# node never pauses, so it runs on while protection drives the carrier.
_ROBOT_LOOP = {"cost_message_scans": 3, "ref_window": (0.0, 6.0), "esc_in_protection": True,
               "wall_clock_dither": True, "on_message": True}

_ESC_ONLY = ModelGuidedParams(
    esc=PerturbationESCParams(update_period=0.3, decay_clock_step=0.5,
                              dither=DitherParams(decay_rate=0.0), project=False),
    supervisor=SupervisorParams(use_lookup=False, r_protect_max=5.0), esc_start="fixed",
    # ESC_only/twist.py's callback_J is commented out (lines 55-65): no cost ever starts the
    # lateral motion.
    lateral=LateralHoldParams(J_go=-math.inf),
    **{**_ROBOT_LOOP, "ref_window": (-2.0, 6.0)})

ESC_PRESETS: dict[str, ModelGuidedParams] = {
    # The robot's model-guided code (Model-guided ESC/src: pred.py, controllers.py, twist.py):
    # the robot's supervisor (SupervisorParams()), no delta_1, no projection, no hysteresis.
    "thesis-deployed": ModelGuidedParams(esc=_ROBOT_ESC, **_ROBOT_LOOP),
    # The thesis text's Algorithm 1 on the robot's ESC timing: EI changes re-initialize through
    # the look-up, a delta_1 fallback (1.5 m, chosen), R_hat projected (thesis 4.2.2).
    "algorithm1": ModelGuidedParams(esc=replace(_ROBOT_ESC, project=True), cost_message_scans=3,
                                    supervisor=ALGORITHM_1, wall_clock_dither=True),
    # thesis-facts' reading of the deployed ESC: one update every 0.5 s on a running median.
    "thesis-0.5s": ModelGuidedParams(
        esc=replace(_ROBOT_ESC, update_period=0.5, decay_clock_step=None),
        **{**_ROBOT_LOOP, "cost_message_scans": None, "on_message": False}),
    # thesis-facts' reading of the ESC-only baseline: the deployed loop without the look-up.
    "no-lookup": ModelGuidedParams(esc=_ROBOT_ESC, supervisor=SupervisorParams(use_lookup=False),
                                   **_ROBOT_LOOP),
    # The robot's own ESC-only baseline (the author's ESC_only/ nodes, which replace the deployed
    # ones): no look-up, a constant dither a0 (its decay and reset are commented out,
    # controllers.py lines 66-72), the ESC started at R_hat = 2 m (controllers.py line 104), no
    # projection of R_hat, and the R_ref window of its speed node (twist.py lines 113-129).
    "esc-only": _ESC_ONLY,
    # The same with the ESC started at the measured range: line 104's commented-out alternative
    # (`self.R = 2#self.range`), which the model-guided code runs. The snapshot's 2 m saves to
    # data/OD13/ (controllers.py lines 29-35), so it is the OD 1.3 run's; the other ODs may have
    # run either.
    "esc-only-measured": replace(_ESC_ONLY, esc_start="measured"),
    # Our design: the look-up is the off-line optimum of the OD its scans estimate (no EI
    # table), so an EI class, right or wrong, never re-initializes it (the thesis 5.4: "once
    # the prediction of EI deviates greatly from the actual one, the system will take longer
    # time"); a large change of environment still comes back through delta_1's fallback.
    # Its protection releases as the robot's does (no hysteresis), so an optimum against the
    # 4.8 m limit is held there.
    "improved": ModelGuidedParams(esc=NewtonESCParams(), cost_median=1, esc_start="table",
                                  supervisor=replace(ALGORITHM_1, relookup_on_ei_change=False,
                                                     protect_hysteresis=0.0),
                                  model_lookup=True),
}


#: The speed law each ESC preset ran with on the robot (its twist.py next to its controllers.py).
SPEED_LAW_OF = {"thesis-deployed": "thesis-deployed", "algorithm1": "thesis-deployed",
                "thesis-0.5s": "thesis-deployed", "no-lookup": "thesis-deployed",
                "esc-only": "thesis-esc-only", "esc-only-measured": "thesis-esc-only",
                "improved": "pid"}
#: The EI classifier each preset runs with by default: the robot's own network for the thesis's
#: methods (shared/reference/thesis_ei_mlp.json), the one trained here for ours.
EI_WEIGHTS_OF = {"thesis-deployed": "thesis", "algorithm1": "thesis", "thesis-0.5s": "thesis",
                 "no-lookup": "thesis", "esc-only": "thesis", "esc-only-measured": "thesis",
                 "improved": "thesis"}


def esc_preset(name: str, **overrides) -> ModelGuidedParams:
    try:
        base = ESC_PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown ESC preset {name!r}; valid: {', '.join(ESC_PRESETS)}") from None
    return replace(base, **overrides) if overrides else base


@dataclass(frozen=True)
class ESCOutput:
    R_ref: float
    J: float
    a: float
    mode: Mode
    v_protect: float
    R_hat: float
    hold_lateral: bool


class ModelGuidedESC(Stateful):
    """Cost + supervisor + ESC. ``step`` is called once per scan with the scan period dt."""

    def __init__(self, params: ModelGuidedParams | None = None,
                 cost: Cost | str = "deployed") -> None:
        self.params = params or ModelGuidedParams()
        self.cost = cost_preset(cost) if isinstance(cost, str) else cost
        esc_p = self.params.esc
        self.esc = (NewtonESC(esc_p) if isinstance(esc_p, NewtonESCParams)
                    else PerturbationESC(esc_p))
        self.supervisor = Supervisor(self.params.supervisor)
        self.costs: deque[float] = deque(maxlen=self.params.cost_message_scans
                                         or self.params.cost_median)
        self.J = 0.0
        self.R_ref = 0.0
        self.esc_rate = Every(self.esc.params.update_period)
        self.od_estimate: float | None = None
        # The map's optima lie within the ESC's own range (improved: up to near the robot's
        # protection limit), so the look-up and the ESC's anchor aim where the ESC may go.
        self.optimum_map = (_cached_map(self.cost, esc_p.r_min, esc_p.r_max)
                            if self.params.model_lookup else None)
        self.restart = False
        self.clock = self.params.dither_phase / esc_p.omega
        # The robot counts every cost sample, in look-up and protection too.
        self.robot_counts = (isinstance(esc_p, PerturbationESCParams)
                             and esc_p.dither.robot_counters)
        self.count_rate = Every(esc_p.update_period)
        self.lateral = LateralHold(self.params.lateral)
        self.out = ESCOutput(R_ref=0.0, J=0.0, a=self.esc.a, mode=Mode.LOOKUP, v_protect=0.0,
                             R_hat=self.esc.R_hat, hold_lateral=True)

    def _model_optimum(self, f: ScanFeatures) -> float | None:
        """The off-line optimum for the OD this run's scans point to (None: use the EI table)."""
        if self.optimum_map is None:
            return None
        if f.valid:
            od = self.optimum_map.od_of(f.R, f.I)
            w = self.params.od_smoothing
            self.od_estimate = od if self.od_estimate is None else (
                (1 - w) * self.od_estimate + w * od)
        return None if self.od_estimate is None else self.optimum_map.optimum(self.od_estimate)

    def _update_esc(self, R: float) -> None:
        if isinstance(self.esc, NewtonESC):
            self.esc.update(self.J, R, anchor=self.supervisor.R_model)
        else:
            self.esc.update(self.J, R, t=self.clock if self.params.wall_clock_dither else None)

    def _esc_start(self, d: Decision, R: float) -> float:
        p = self.params
        if p.esc_start == "fixed":
            return p.esc_start_m
        return d.R_lookup if p.esc_start == "table" and self.supervisor.ei > 0 else R

    def _window(self, d: Decision) -> Decision:
        """The robot speed node's stop on an R_ref outside (lo, hi) (its twist.py): beyond hi
        the loop starts again, through the look-up if it has one, else with a new ESC."""
        lo, hi = self.params.ref_window
        if d.mode != Mode.ESC or lo < self.R_ref < hi:
            return d
        if self.R_ref >= hi and self.supervisor.params.use_lookup:
            self.supervisor.mode = Mode.LOOKUP
        else:
            self.restart = self.R_ref >= hi
        return Decision(Mode.PROTECT, d.R_lookup, False, 0.0)

    def _cost(self, f: ScanFeatures) -> bool:
        """Take this scan's cost; True when a cost message goes out (robot presets)."""
        if not f.valid:
            return False
        self.costs.append(self.cost.of_scan(f.I, f.PN, f.FOV))
        n = self.params.cost_message_scans
        if n is None:
            self.J = statistics.median(self.costs)
            return False
        if len(self.costs) < n:
            return False
        self.J = statistics.median(self.costs)
        self.costs.clear()
        return True

    def step(self, f: ScanFeatures, ei: int, dt: float) -> ESCOutput:
        message = self._cost(f)
        if self.params.on_message and not message:
            self.clock += dt
            return self.out  # the robot's nodes wait for the next message
        by_message = self.params.cost_message_scans is not None
        d = self.supervisor.step(f.R, f.valid, ei, self._model_optimum(f), dt)
        if d.reinit_esc or (self.restart and f.valid):
            self.esc.reset(self._esc_start(d, f.R))
            self.esc_rate.reset()
            self.restart = False
        # Through protection the ESC runs on only where it ran before (the robot's ESC node
        # runs once the look-up has handed over, whatever the speed node does).
        runs = d.mode == Mode.ESC or (self.params.esc_in_protection and d.mode == Mode.PROTECT
                                      and (self.supervisor.resume == Mode.ESC
                                           or not self.supervisor.params.use_lookup))
        if runs and f.valid and self.supervisor.started:
            if message if by_message else self.esc_rate.tick(dt):
                self._update_esc(f.R)
            self.R_ref = self.esc.R_ref
        else:
            # The robot's look-up also answers each message while protection drives.
            if d.mode == Mode.LOOKUP or (self.params.on_message and d.mode == Mode.PROTECT):
                self.R_ref = d.R_lookup
            counted = message if by_message else f.valid and self.count_rate.tick(dt)
            if self.robot_counts and counted:
                p = self.esc.params
                self.esc.dither.count(self.J > p.J_abn, self.J < p.J_stab)
        if self.params.ref_window is not None:
            d = self._window(d)
        self.clock += dt
        hold = self.lateral.step(self.J, d.mode, d.reinit_esc and d.mode == Mode.ESC, dt,
                                 message if by_message else None)
        self.out = ESCOutput(R_ref=self.R_ref, J=self.J, a=self.esc.a, mode=d.mode,
                             v_protect=d.v_protect, R_hat=self.esc.R_hat, hold_lateral=hold)
        return self.out


@functools.lru_cache(maxsize=8)
def _cached_map(cost: Cost, r_min: float, r_max: float) -> OptimumMap:
    return committed_map(cost, r_min, r_max) or optimum_map(cost, r_min, r_max)


def build_model_guided(method: str = "thesis-deployed", cost: str = "deployed",
                       delta0: float | None = None, delta1: float | None = None,
                       dither_phase: float = 0.0, start_time: float = 0.0) -> ModelGuidedESC:
    """A ModelGuidedESC from a preset, with optional supervisor thresholds and dither phase,
    whose run clock starts at ``start_time``. A delta1 of None or 0 keeps the preset's own (the
    robot's presets have none)."""
    params = esc_preset(method, dither_phase=dither_phase)
    changes = {k: v for k, v in (("delta0", delta0), ("delta1", delta1 or None)) if v is not None}
    if changes:
        params = replace(params, supervisor=replace(params.supervisor, **changes))
    model = ModelGuidedESC(params, cost=cost)
    model.clock += start_time
    return model


@dataclass(frozen=True)
class ESCSettings:
    """The ESC component's tunable parameters; a change rebuilds its ModelGuidedESC."""

    method: str = "thesis-deployed"
    cost: str = "deployed"
    delta0: float = 0.4
    delta1: float = 0.0  # 0: the preset's own (none for the robot's, 1.5 m for algorithm1)
    dither_phase: float = 0.0


class ESCComponent(Stateful):
    """What the ModelGuidedESC FMU runs: the ESC for its settings, rebuilt when one changes
    mid-run, with the run's clock going on (the dither's phase stays the run clock's)."""

    def __init__(self, settings: ESCSettings) -> None:
        self.settings = settings
        self.esc = self._build(0.0)
        self.started = False

    def _build(self, t: float) -> ModelGuidedESC:
        s = self.settings
        return build_model_guided(s.method, s.cost, s.delta0, s.delta1, s.dither_phase,
                                  start_time=t)

    def step(self, f: ScanFeatures, ei: int, dt: float, settings: ESCSettings,
             t: float) -> ESCOutput:
        if not self.started or (settings is not self.settings and settings != self.settings):
            self.settings, self.started = settings, True
            self.esc = self._build(t)  # the first step learns the run's start time
        return self.esc.step(f, ei, dt)
