"""Carrier FMU: omni-wheel kinematics with motor lags, velocity commands in, pose out."""

from fmus.lidar_esc_fmi import LidarEscSlave
from models.carrier import OmniCarrier


class Carrier(LidarEscSlave):
    description = "Four-omni-wheel carrier with first-order motor lags and speed limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("v_x", 0.0, "input", unit="m/s", description="body x velocity command")
        d("v_y", 0.0, "input", unit="m/s", description="body y velocity command")
        d("w_z", 0.0, "input", unit="rad/s", description="angular velocity command")
        # Tunable so that --set can change them between runs; read once, at initialization.
        d("x0", 7.0, "parameter", unit="m", description="initial x, read at initialization")
        d("y0", 0.0, "parameter", unit="m", description="initial y, read at initialization")
        d("heading0", 0.0, "parameter", unit="rad",
          description="initial heading, read at initialization")
        d("x", 7.0, "output", unit="m", description="x")
        d("y", 0.0, "output", unit="m", description="y")
        d("heading", 0.0, "output", unit="rad", description="heading")

    def exit_initialization_mode(self):
        self.model = OmniCarrier(x=self.x0, y=self.y0, heading=self.heading0)
        self.x, self.y, self.heading = self.x0, self.y0, self.heading0

    def do_step(self, current_time, step_size):
        self.model.step(self.v_x, self.v_y, self.w_z, step_size)
        self.x, self.y, self.heading = self.model.x, self.model.y, self.model.heading
        return True
