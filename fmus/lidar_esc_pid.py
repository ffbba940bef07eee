"""SpeedController FMU: range error to carrier velocity, with protection and heading hold."""

from fmus.lidar_esc_fmi import LidarEscSlave
from models.speed_controller import CarrierCommand
from models.supervisor import Mode

_MODES = {int(m): m for m in Mode}  # an enum call per step costs more than the law itself


class SpeedController(LidarEscSlave):
    description = "Range-tracking speed controller: thesis-deployed law or a designed PID"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        d("R", 0.0, "input", unit="m", min=0.0, description="measured range")
        d("R_ref", 0.0, "input", unit="m", description="range reference")
        d("v_protect", 0.0, "input", unit="m/s",
          description="protection x velocity, + toward the target")
        d("heading", 0.0, "input", unit="rad", description="carrier heading")
        d("mode", 0, "input", min=min(Mode), max=max(Mode),
          description="0 look-up, 1 ESC, 2 protection")
        d("hold_lateral", True, "input", description="hold Experiment II's lateral motion")
        d("controller", "thesis-deployed", "parameter",
          description="thesis-deployed | thesis-esc-only | pid (a change re-initializes)")
        d("lateral_speed", 0.0, "parameter", unit="m/s", description="Experiment II y speed")
        d("v_x", 0.0, "output", unit="m/s", description="x velocity command, + toward the target")
        d("v_y", 0.0, "output", unit="m/s", description="y velocity command")
        d("w_z", 0.0, "output", unit="rad/s", description="angular velocity command")

    def exit_initialization_mode(self):
        self.model = CarrierCommand(self.controller, self.lateral_speed)

    def do_step(self, current_time, step_size):
        self.model.configure(self.controller, self.lateral_speed)  # tunable
        mode = _MODES.get(self.mode)
        self.v_x, self.v_y, self.w_z = self.model.step(
            self.R, self.R_ref, Mode(self.mode) if mode is None else mode, self.v_protect,
            self.hold_lateral, self.heading, step_size)
        return True
