"""Carrier FMU: omni-wheel kinematics with motor lags, velocity commands in, pose out."""

from lidar_esc_fmi import LidarEscSlave
from lidar_esc_models.carrier import OmniCarrier


class Carrier(LidarEscSlave):
    description = "Four-omni-wheel carrier with first-order motor lags and speed limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("v_x", 0.0, "input")
        d("v_y", 0.0, "input")
        d("w_z", 0.0, "input")
        # Tunable so that --set can change them between runs; read once, at initialization.
        d("x0", 7.0, "parameter", description="initial x (m), read at initialization")
        d("y0", 0.0, "parameter", description="initial y (m), read at initialization")
        d("heading0", 0.0, "parameter", description="initial heading (rad), read at init")
        d("x", 7.0, "output", description="x (m)")
        d("y", 0.0, "output", description="y (m)")
        d("heading", 0.0, "output", description="heading (rad)")

    def exit_initialization_mode(self):
        self.model = OmniCarrier(x=self.x0, y=self.y0, heading=self.heading0)
        self.x, self.y, self.heading = self.x0, self.y0, self.heading0

    def do_step(self, current_time, step_size):
        self.model.step(self.v_x, self.v_y, self.w_z, step_size)
        self.x, self.y, self.heading = self.model.x, self.model.y, self.model.heading
        return True
