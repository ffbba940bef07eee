"""A user's own extremum seeking controller for the loop's esc slot, in under 60 lines.

    lidar-esc run examples/my_esc.yaml              # in-process (examples/loop_my_esc.yaml)
    lidar-esc build-fmus examples/my_esc.py --out build/examples      # the same, as an FMU
    lidar-esc run examples/my_esc.yaml --swap esc=build/examples/MyESC.fmu

Classic perturbation ESC (Krstic and Wang 2000): R_ref = R_hat + a sin(w t); J is high-pass
filtered, demodulated by the dither and integrated into R_hat, normalised by the cost's scale.
Its gains are a user's hand-picked choice, not the thesis's.
"""

import math

from fmus.lidar_esc_fmi import LidarEscSlave
from models.cost import cost_preset


class MyESC(LidarEscSlave):
    description = "A perturbation ESC written as a user would (examples/my_esc.py)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = self.declare
        self.declare_feature_inputs()
        d("EI", 0, "input", min=0, max=4, description="environment index (not used)")
        d("a", 0.2, "parameter", unit="m", min=0.0, description="dither amplitude")
        d("w", 0.6, "parameter", unit="rad/s", min=0.0, description="dither frequency")
        d("k", 0.5, "parameter", unit="m/s", min=0.0, description="integrator gain")
        d("R_ref", 0.0, "output", unit="m", description="range reference")
        d("J", 0.0, "output", unit="1", description="cost, thesis-deployed weights")
        d("mode", 1, "output", min=0, max=2, description="always 1: ESC")
        d("v_protect", 0.0, "output", unit="m/s", description="no protection: 0")
        d("hold_lateral", True, "output", description="no lateral motion")

    def exit_initialization_mode(self):
        self.model = {"R_hat": None, "J_lp": 0.0}  # JSON data: checkpoints keep it

    def do_step(self, t, h):
        s, J = self.model, float(cost_preset("deployed")(self.I, self.PN, self.FOV))
        if not self.valid:  # nothing seen: hold still
            self.R_ref, self.J = (s["R_hat"] or self.R), J
            return True
        if s["R_hat"] is None:
            s["R_hat"], s["J_lp"] = self.R, J
        s["J_lp"] += min(1.0, h * self.w / 2) * (J - s["J_lp"])  # low-pass; J - J_lp is high
        grad = (J - s["J_lp"]) * math.sin(self.w * t) / (1.0 + abs(s["J_lp"]))
        s["R_hat"] = min(max(s["R_hat"] - self.k * grad * h, 0.8), 4.7)
        self.R_ref, self.J = s["R_hat"] + self.a * math.sin(self.w * t), J
        return True
