"""Plain-Python closed loop: every model of the loop, stepped together with no FMI.

The step order is the co-simulation's Gauss-Seidel order: sensor -> EI -> ESC -> speed
controller -> carrier, each reading the outputs its predecessors produced in the same step, and
the sensor reading the carrier pose of the previous step. It is the reference the FMU
co-simulation must match, and the baseline for its speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.carrier import OmniCarrier
from models.ei_classifier import VotingEI, load_named_weights
from models.environment import Environment, Segment
from models.features import scan_features
from models.model_guided import EI_WEIGHTS_OF, SPEED_LAW_OF, ModelGuidedESC, esc_preset
from models.sensor import LidarSensor
from models.speed_controller import CarrierCommand


@dataclass(frozen=True)
class Event:
    """At time t, set the environment's OD (and optionally the visibility)."""

    t: float
    od: float | None = None
    visibility_m: float | None = None


@dataclass(frozen=True)
class LoopConfig:
    od: float = 1.9
    target: str = "wooden_door"
    visibility_m: float = math.inf
    start_range_m: float = 3.0
    duration_s: float = 200.0
    dt: float = 0.1
    method: str = "thesis-deployed"
    cost: str = "deployed"
    controller: str | None = None  # None: the method's default
    seed: int = 0
    segments: tuple[Segment, ...] | None = None  # Experiment II layout; None: one wall
    lateral_speed_mps: float = 0.0  # Experiment II: carrier speed along y
    events: tuple[Event, ...] = field(default_factory=tuple)
    ei_weights: str | None = None  # a name or a path; None: the method's (EI_WEIGHTS_OF)
    dither_phase: float = 0.0  # rad, at t = 0 (the robot's came from the ROS clock)

    def environment(self, od: float | None = None, visibility: float | None = None,
                    target_x: float = 10.0) -> Environment:
        od = self.od if od is None else od
        vis = self.visibility_m if visibility is None else visibility
        segments = self.segments or (Segment(target_x, self.target),)
        return Environment(od=od, visibility_m=vis, segments=segments)


class ClosedLoop:
    """Builds the five models from a config and steps them at the scan period."""

    TARGET_X = 10.0

    def __init__(self, cfg: LoopConfig) -> None:
        self.cfg = cfg
        self.env = cfg.environment(target_x=self.TARGET_X)
        self.sensor = LidarSensor(seed=cfg.seed)
        weights = load_named_weights(cfg.ei_weights or EI_WEIGHTS_OF[cfg.method])
        self.ei = VotingEI(weights)
        self.esc = ModelGuidedESC(esc_preset(cfg.method, dither_phase=cfg.dither_phase),
                                  cost=cfg.cost)
        self.command = CarrierCommand(cfg.controller or SPEED_LAW_OF[cfg.method],
                                      cfg.lateral_speed_mps)
        wall_x = self.env.segments[0].x
        self.carrier = OmniCarrier(x=wall_x - cfg.start_range_m)
        self.events = sorted(cfg.events, key=lambda e: e.t)
        self.t = 0.0

    def _apply_events(self, t: float) -> None:
        # Before the step at the first t >= t_event, as the co-simulation master does.
        while self.events and self.events[0].t <= t + 1e-9:
            e = self.events.pop(0)
            self.env = Environment(
                od=self.env.od if e.od is None else e.od,
                visibility_m=self.env.visibility_m if e.visibility_m is None else e.visibility_m,
                segments=self.env.segments)

    def step(self) -> dict:
        cfg, c = self.cfg, self.carrier
        self._apply_events(self.t)
        f = scan_features(self.sensor.scan(c.x, c.y, c.heading, self.env))
        ei = self.ei.step(f)
        out = self.esc.step(f, ei, cfg.dt)
        v_x, v_y, w_z = self.command.step(f.R, out.R_ref, out.mode, out.v_protect, out.hold_lateral,
                                          c.heading, cfg.dt)
        c.step(v_x, v_y, w_z, cfg.dt)
        self.t += cfg.dt
        # Labelled like a co-simulation row: the values at the end of the step.
        return {"time": self.t, **f.as_dict(), "EI": ei, "R_ref": out.R_ref, "J": out.J,
                "a": out.a, "mode": int(out.mode), "v_x": v_x, "v_y": v_y, "w_z": w_z,
                "x": c.x, "y": c.y, "heading": c.heading}

    def run(self) -> dict[str, np.ndarray]:
        n = round(self.cfg.duration_s / self.cfg.dt)
        rows = [self.step() for _ in range(n)]
        return {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
