"""DiffDriveCarrier FMU: a differential-drive carrier for the carrier slot (no sideways motion)."""

from fmus.lidar_esc_fmi import LidarEscSlave
from models.diff_drive import DiffDriveCarrier as DiffDrive


class DiffDriveCarrier(LidarEscSlave):
    description = "Two-wheel differential-drive carrier with motor lags; v_y has no effect"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("v_x", 0.0, "input", unit="m/s", description="body x velocity command")
        d("v_y", 0.0, "input", unit="m/s",
          description="body y velocity command: a differential drive cannot follow it")
        d("w_z", 0.0, "input", unit="rad/s", description="angular velocity command")
        d("x0", 7.0, "parameter", unit="m", description="initial x, read at initialization")
        d("y0", 0.0, "parameter", unit="m", description="initial y, read at initialization")
        d("heading0", 0.0, "parameter", unit="rad",
          description="initial heading, read at initialization")
        d("x", 7.0, "output", unit="m", description="x")
        d("y", 0.0, "output", unit="m", description="y")
        d("heading", 0.0, "output", unit="rad", description="heading")

    def exit_initialization_mode(self):
        self.model = DiffDrive(x=self.x0, y=self.y0, heading=self.heading0)
        self.x, self.y, self.heading = self.x0, self.y0, self.heading0

    def do_step(self, current_time, step_size):
        self.model.step(self.v_x, self.v_y, self.w_z, step_size)
        self.x, self.y, self.heading = self.model.x, self.model.y, self.model.heading
        return True
