"""Carrier FMU: omni-wheel kinematics with motor lags, velocity commands in, pose out."""

from fmus.lidar_esc_fmi import LidarEscSlave
from models.carrier import OmniCarrier


class Carrier(LidarEscSlave):
    description = "Four-omni-wheel carrier with first-order motor lags and speed limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_carrier_variables()

    def exit_initialization_mode(self):
        self.model = OmniCarrier(x=self.x0, y=self.y0, heading=self.heading0)
        self.x, self.y, self.heading = self.x0, self.y0, self.heading0

    def do_step(self, current_time, step_size):
        self.model.step(self.v_x, self.v_y, self.w_z, step_size)
        self.x, self.y, self.heading = self.model.x, self.model.y, self.model.heading
        return True
