"""A load source whose output is not ready during initialization: F = 0 until
fmi2ExitInitializationMode, then the parameters F_x, F_y, F_z. It takes the bearing's
displacement as an input, so that a master sees a loop through the bearing and breaks it.
The partner of the loop-initialization tests (tests/python/test_coupling.py)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class load(Fmi2Slave):
    author = "SABB developers"
    description = "Load source, ready only after initialization (test partner of sabb.fmu)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.load_x, self.load_y, self.load_z = 0.0, 2000.0, 40.0
        self.F_x = self.F_y = self.F_z = 0.0
        self.delta_y = 0.0
        for axis in "xyz":
            self.register_variable(
                Real(f"load_{axis}", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                     description=f"Load along {axis} once initialized (N)")
            )
            self.register_variable(Real(f"F_{axis}", causality=Fmi2Causality.output, description=f"Load along {axis} (N)"))
        self.register_variable(Real("delta_y", causality=Fmi2Causality.input, description="Bearing displacement (m)"))

    def exit_initialization_mode(self):
        self.F_x, self.F_y, self.F_z = self.load_x, self.load_y, self.load_z

    def do_step(self, current_time, step_size):
        return True
