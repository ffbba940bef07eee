"""LidarSensor FMU: carrier pose and environment in, scan features out."""

from lidar_esc_fmi import LidarEscSlave
from lidar_esc_models.sensor_component import SensorComponent


class LidarSensor(LidarEscSlave):
    description = "LS02A-like LiDAR with ND filter, fog and target layout (lidar-esc)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("x", 0.0, "input", description="carrier x (m)")
        d("y", 0.0, "input", description="carrier y (m)")
        d("heading", 0.0, "input", description="carrier heading (rad)")
        d("od", 0.0, "parameter", description="ND filter optical density on the emitter")
        d("visibility_m", 0.0, "parameter",
          description="fog/rain meteorological optical range (m); 0 means clear air")
        d("target", "wooden_door", "parameter", description="material of the single target")
        d("target_x", 10.0, "parameter", description="x of the target surface (m)")
        d("reflectivity", 1.0, "parameter",
          description="scale on the targets' tabulated reflectivity, 0 to 10 (1: as tabulated)")
        d("gain", 1.0, "parameter",
          description="intensity response gain, (0, 10] (1: as calibrated on Table 5.1)")
        d("exponent_shift", 0.0, "parameter",
          description="shift of the response curves' exponent b, [-1, 1] (0: Table 5.1)")
        d("intensity_noise", 0.05, "parameter",
          description="beam intensity noise before the driver's steps of 100, relative "
                      "1-sigma, [0, 1]")
        d("psd_limit_m", 4.9, "parameter",
          description="range beyond which a beam returns nothing (the PSD's limit), [1, 10] m")
        d("layout", "", "parameter",
          description="Experiment II layout 'x:material:y_min:y_max;...' (empty: one target)")
        d("seed", 0, "parameter", "fixed", description="noise seed")
        for name, desc in (("R", "mean range of valid returns (m)"),
                           ("I", "mean intensity of valid returns"),
                           ("beta", "R^2 I (thesis Eq. 2.7)"),
                           ("PN", "number of valid returns"),
                           ("FOV", "pi R^2 PN / 360 (m^2, thesis Eq. 4.1)")):
            d(name, 0.0, "output", description=desc)
        d("valid", False, "output", description="the scan has at least one valid return")

    def _settings(self):
        return (self.od, self.visibility_m, self.target, self.target_x, self.layout,
                self.reflectivity, self.gain, self.exponent_shift, self.intensity_noise,
                self.psd_limit_m)

    def exit_initialization_mode(self):
        self.model = SensorComponent(self.seed)
        self.model.configure(*self._settings())

    def do_step(self, current_time, step_size):
        f = self.model.step(self.x, self.y, self.heading, *self._settings())
        self.R, self.I, self.beta, self.PN, self.FOV, self.valid = (
            f.R, f.I, f.beta, f.PN, f.FOV, f.valid)
        return True
