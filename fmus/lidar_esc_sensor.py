"""LidarSensor FMU: carrier pose and environment in, scan features out."""

import math

from fmus.lidar_esc_fmi import LidarEscSlave
from models.detector import MAX_INTENSITY
from models.environment import MAX_REFLECTIVITY
from models.sensor import (
    MAX_EXPONENT_SHIFT,
    MAX_INTENSITY_NOISE,
    MAX_RESPONSE_GAIN,
    PSD_LIMITS_M,
    SensorParams,
)
from models.sensor_component import SensorComponent

_P = SensorParams()
_R_MAX = PSD_LIMITS_M[1]  # no valid return lies beyond the PSD limit, which is at most this
_FOV_MAX = math.pi * _R_MAX**2 * _P.n_beams / 360.0  # thesis Eq. 4.1 at R_MAX, every beam


class LidarSensor(LidarEscSlave):
    description = "LS02A-like LiDAR with ND filter, fog and target layout (lidar-esc)"
    scan_clocked = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("x", 0.0, "input", unit="m", description="carrier x")
        d("y", 0.0, "input", unit="m", description="carrier y")
        d("heading", 0.0, "input", unit="rad", description="carrier heading")
        d("od", 0.0, "parameter", unit="1", min=0.0,
          description="ND filter optical density on the emitter")
        d("visibility_m", 0.0, "parameter", unit="m", min=0.0,
          description="fog/rain meteorological optical range; 0 means clear air")
        d("target", "wooden_door", "parameter", description="material of the single target")
        d("target_x", 10.0, "parameter", unit="m", description="x of the target surface")
        d("reflectivity", 1.0, "parameter", unit="1", min=0.0, max=MAX_REFLECTIVITY,
          description="scale on the targets' tabulated reflectivity (1: as tabulated)")
        d("gain", 1.0, "parameter", unit="1", min=0.0, max=MAX_RESPONSE_GAIN,
          description="intensity response gain, above 0 (1: as calibrated on Table 5.1)")
        d("exponent_shift", 0.0, "parameter", unit="1", min=-MAX_EXPONENT_SHIFT,
          max=MAX_EXPONENT_SHIFT,
          description="shift of the response curves' exponent b (0: Table 5.1)")
        d("intensity_noise", _P.intensity_noise_frac, "parameter", unit="1", min=0.0,
          max=MAX_INTENSITY_NOISE,
          description="beam intensity noise before the driver's steps of 100, relative 1-sigma")
        d("psd_limit_m", _P.psd_range_limit_m, "parameter", unit="m", min=PSD_LIMITS_M[0],
          max=PSD_LIMITS_M[1],
          description="range beyond which a beam returns nothing (the PSD's limit)")
        d("layout", "", "parameter",
          description="Experiment II layout 'x:material:y_min:y_max;...' (empty: one target)")
        d("seed", 0, "parameter", "fixed", min=0, description="noise seed")
        d("R", 0.0, "output", unit="m", min=0.0, max=_R_MAX,
          description="mean range of valid returns (0: none)")
        d("I", 0.0, "output", unit="1", min=0.0, max=MAX_INTENSITY,
          description="mean intensity of valid returns (the driver's reading)")
        d("beta", 0.0, "output", unit="m2", min=0.0, max=_R_MAX**2 * MAX_INTENSITY,
          description="R^2 I (thesis Eq. 2.7)")
        d("PN", 0.0, "output", unit="1", min=0.0, max=float(_P.n_beams),
          description="number of valid returns")
        d("FOV", 0.0, "output", unit="m2", min=0.0, max=_FOV_MAX,
          description="pi R^2 PN / 360 (thesis Eq. 4.1)")
        d("valid", False, "output", description="the scan has at least one valid return")

    def _settings(self):
        return (self.od, self.visibility_m, self.target, self.target_x, self.layout,
                self.reflectivity, self.gain, self.exponent_shift, self.intensity_noise,
                self.psd_limit_m)

    def exit_initialization_mode(self):
        self.model = SensorComponent(self.seed)
        self.model.configure(*self._settings())

    def do_step(self, current_time, step_size):
        self.check_scan_step(step_size)
        f = self.model.step(self.x, self.y, self.heading, *self._settings())
        self.R, self.I, self.beta, self.PN, self.FOV, self.valid = (
            f.R, f.I, f.beta, f.PN, f.FOV, f.valid)
        return True
