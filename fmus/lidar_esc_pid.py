"""SpeedController FMU: range error to carrier velocity, with protection and heading hold."""

from lidar_esc_fmi import LidarEscSlave
from lidar_esc_models.speed_controller import CarrierCommand
from lidar_esc_models.supervisor import Mode


class SpeedController(LidarEscSlave):
    description = "Range-tracking speed controller: thesis-deployed law or a designed PID"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("R", 0.0, "input")
        d("R_ref", 0.0, "input")
        d("v_protect", 0.0, "input")
        d("heading", 0.0, "input")
        d("mode", 0, "input")
        d("hold_lateral", True, "input")
        d("controller", "thesis-deployed", "parameter",
          description="thesis-deployed | thesis-esc-only | pid (a change "
                      "re-initializes)")
        d("lateral_speed", 0.0, "parameter", description="Experiment II y speed (m/s)")
        d("v_x", 0.0, "output", description="x velocity command, + toward the target (m/s)")
        d("v_y", 0.0, "output", description="y velocity command (m/s)")
        d("w_z", 0.0, "output", description="angular velocity command (rad/s)")

    def exit_initialization_mode(self):
        self.model = CarrierCommand(self.controller, self.lateral_speed)

    def do_step(self, current_time, step_size):
        self.model.configure(self.controller, self.lateral_speed)  # tunable
        self.v_x, self.v_y, self.w_z = self.model.step(
            self.R, self.R_ref, Mode(self.mode), self.v_protect, self.hold_lateral, self.heading,
            step_size)
        return True
