"""DiffDriveCarrier FMU: a differential-drive carrier for the carrier slot (no sideways motion)."""

from fmus.lidar_esc_fmi import LidarEscSlave
from models.diff_drive import DiffDriveCarrier as DiffDrive


class DiffDriveCarrier(LidarEscSlave):
    description = "Two-wheel differential-drive carrier with motor lags; v_y has no effect"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_carrier_variables()

    def exit_initialization_mode(self):
        self.model = DiffDrive(x=self.x0, y=self.y0, heading=self.heading0)
        self.x, self.y, self.heading = self.x0, self.y0, self.heading0

    def do_step(self, current_time, step_size):
        self.model.step(self.v_x, self.v_y, self.w_z, step_size)
        self.x, self.y, self.heading = self.model.x, self.model.y, self.model.heading
        return True
