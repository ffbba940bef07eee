"""Two blocks as another tool names them, as plain pythonfmu classes (no lidar-esc base, no
units): a comparison Feedback (y = u1 - u2, as Modelica.Blocks.Math.Feedback) and a PI
controller (y = k (u + xi / Ti), xi' = u, the proportional and integral parts of
Modelica.Blocks.Continuous.PID). examples/pid_blocks.yaml makes the pid slot of them, each
run in-process (`python: blocks.py:PI`); pythonfmu's builder builds one class a module, so an
FMU of one is a module of its own."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Feedback(Fmi2Slave):
    description = "y = u1 - u2"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u1 = self.u2 = self.y = 0.0
        for name in ("u1", "u2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        self.y = self.u1 - self.u2
        return True


class PI(Fmi2Slave):
    description = "y = k (u + xi / Ti), xi' = u (forward Euler over each step)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = self.y = self.xi = 0.0
        self.k, self.Ti = 1.0, 10.0
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))
        for name in ("k", "Ti"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        self.xi += step_size * self.u
        self.y = self.k * (self.u + self.xi / self.Ti)
        return True
