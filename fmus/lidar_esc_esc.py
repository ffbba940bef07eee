"""ModelGuidedESC FMU: cost J, look-up/ESC switching supervisor and the ESC."""

import math

from fmus.lidar_esc_fmi import LidarEscSlave
from models.features import ScanFeatures
from models.model_guided import ESCComponent, ESCSettings
from models.supervisor import Mode
from models.thesis_tables import EI_OF_OD


class ModelGuidedESC(LidarEscSlave):
    description = "Model-guided extremum seeking control of the LiDAR detection range"
    scan_clocked = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._key = self._made = None  # the last settings and their ESCSettings
        d = self.declare
        self.declare_feature_inputs()
        d("EI", 0, "input", min=0, max=max(EI_OF_OD.values()),
          description="environment index 1..4 (0: none yet)")
        d("method", "thesis-deployed", "parameter",
          description="thesis-deployed | algorithm1 | thesis-0.5s | improved | esc-only | "
                      "esc-only-measured | no-lookup (a change re-initializes)")
        d("cost", "deployed", "parameter", description="deployed | eq5.1")
        d("delta0", 0.4, "parameter", unit="m", min=0.0,
          description="look-up -> ESC switch error")
        d("delta1", 0.0, "parameter", unit="m", min=0.0,
          description="ESC -> look-up fallback error; 0: the method's own (none on the robot)")
        # A phase: any other value is one of these plus whole turns, and a huge one (1e308)
        # overflows the dither's clock once the ESC starts.
        d("dither_phase", 0.0, "parameter", unit="rad", min=-2 * math.pi, max=2 * math.pi,
          description="dither phase at t = 0; the robot's came from the ROS clock "
                      "(a change re-initializes; the run's clock goes on)")
        d("R_ref", 0.0, "output", unit="m", description="range reference")
        d("J", 0.0, "output", unit="1", description="cost (median of 3 scans)")
        d("a", 0.0, "output", unit="m", min=0.0, description="dither amplitude")
        d("R_hat", 0.0, "output", unit="m", description="ESC estimate")
        d("v_protect", 0.0, "output", unit="m/s",
          description="protection x velocity, + toward the target")
        d("mode", 0, "output", min=min(Mode), max=max(Mode),
          description="0 look-up, 1 ESC, 2 protection")
        d("hold_lateral", True, "output",
          description="Experiment II's lateral motion waits (the robot's J counts)")

    def _settings(self):
        key = (self.method, self.cost, self.delta0, self.delta1, self.dither_phase)
        if key != self._key:  # the same object while nothing changed (compared by identity)
            self._key, self._made = key, ESCSettings(*key)
        return self._made

    def exit_initialization_mode(self):
        self.model = ESCComponent(self._settings())  # builds, and so checks, the settings

    def do_step(self, current_time, step_size):
        self.check_scan_step(step_size)
        f = ScanFeatures(self.R, self.I, self.beta, self.PN, self.FOV, self.valid)
        out = self.model.step(f, self.EI, step_size, self._settings(), current_time)
        self.R_ref, self.J, self.a, self.R_hat = out.R_ref, out.J, out.a, out.R_hat
        self.v_protect, self.mode = out.v_protect, int(out.mode)
        self.hold_lateral = out.hold_lateral
        return True
