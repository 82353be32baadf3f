"""A drivetrain: a motor with a linear torque-speed curve, T = T_stall*(1 - omega/omega_free),
on the shaft inertia J with viscous loss b: J*omega' = T - b*omega. Output: omega_s (rad/s)
for the bearings. Integrated exactly over each step (a linear ODE)."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class drivetrain(Fmi2Slave):
    author = "SABB developers"
    description = "Motor and shaft inertia giving the shaft speed omega_s"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.J, self.b, self.T_stall, self.omega_free = 0.01, 1e-3, 20.0, 100.0
        self.omega_s = 0.0
        for name, unit in [("J", "kg.m2"), ("b", "N.m.s"), ("T_stall", "N.m"), ("omega_free", "rad/s")]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=f"{name} ({unit})"))
        self.register_variable(Real("omega_s", causality=Fmi2Causality.output, description="Shaft speed (rad/s)"))

    def do_step(self, current_time, step_size):
        # J w' = T_stall - (T_stall/omega_free + b) w: w -> w_inf exponentially.
        rate = (self.T_stall / self.omega_free + self.b) / self.J
        w_inf = self.T_stall / (rate * self.J)
        self.omega_s = w_inf + (self.omega_s - w_inf) * math.exp(-rate * step_size)
        return True
