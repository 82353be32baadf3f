"""A rigid disk rotor on one bearing force element (sabb_element.fmu): mass M under its
load, its weight, sabb's unbalance M*(e + |q_xy|)*omega_s^2 turning with the shaft angle
(eq. 23), and -Ft from the bearing. With coupling = 1 the bearing force is
linearised over the step with the element's kt_ij and ct_ij outputs,
Ft + K*(q - q_a) + C*(v - v_a), and the mass integrated exactly under it (matrix
exponential); q_a is the state the element last saw: the start of the step for a
Gauss-Seidel master (lin_point = 0), the previous communication point for a Jacobi
master such as libcosim's fixed-step algorithm (lin_point = 1). coupling = 0 holds Ft."""

import numpy as np
from scipy.linalg import expm
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

AXES = "xyz"


class rigid_rotor(Fmi2Slave):
    author = "SABB developers"
    description = "Rigid rotor mass on one sabb_element bearing"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.M, self.g, self.e = 2.0, 9.81, 0.0
        self.omega_s, self._theta = 0.0, 0.0
        self.coupling, self.lin_point = 1, 1
        for a in AXES:
            setattr(self, f"F_{a}", 0.0)
            setattr(self, f"delta0_{a}", 0.0)
            setattr(self, f"delta_{a}", 0.0)
            setattr(self, f"v_{a}", 0.0)
            setattr(self, f"Ft_{a}", 0.0)
            setattr(self, f"ct_{a}{a}", 0.0)
            for b in AXES:
                setattr(self, f"kt_{a}{b}", 0.0)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Real("M", description="Rotor mass (kg)", **fixed))
        self.register_variable(Real("g", description="Gravity along +y (m/s2)", **fixed))
        self.register_variable(Real("e", description="Mass eccentricity (m)", **fixed))
        self.register_variable(Real("omega_s", causality=Fmi2Causality.input, description="Shaft speed (rad/s)"))
        self.register_variable(Integer("coupling", description="0 explicit, 1 linear-implicit", **fixed))
        self.register_variable(Integer("lin_point", description="0 Gauss-Seidel master, 1 Jacobi master", **fixed))
        for a in AXES:
            self.register_variable(Real(f"F_{a}", description=f"Load on the rotor along {a} (N)", **fixed))
            self.register_variable(Real(f"delta0_{a}", description=f"Initial displacement along {a} (m)", **fixed))
        for a in AXES:
            self.register_variable(Real(f"delta_{a}", causality=Fmi2Causality.output, description="Journal displacement (m)"))
        for a in AXES:
            self.register_variable(Real(f"v_{a}", causality=Fmi2Causality.output, description="Journal velocity (m/s)"))
        for a in AXES:
            self.register_variable(Real(f"Ft_{a}", causality=Fmi2Causality.input, description="Bearing force Ft (N); the rotor receives -Ft"))
        for a in AXES:
            for b in AXES:
                self.register_variable(Real(f"kt_{a}{b}", causality=Fmi2Causality.input, description="dFt/d(delta) (N/m)"))
        for a in AXES:
            self.register_variable(Real(f"ct_{a}{a}", causality=Fmi2Causality.input, description="dFt/dv (N.s/m)"))
        self._q = self._v = self._q_seen = self._v_seen = None

    def enter_initialization_mode(self):
        # The outputs are valid during initialization: masters transfer them then.
        self._start()

    def exit_initialization_mode(self):
        # Parameters may have been set in initialization mode.
        self._start()

    def _start(self):
        self._q = np.array([getattr(self, f"delta0_{a}") for a in AXES])
        self._v = np.zeros(3)
        self._q_seen, self._v_seen = self._q.copy(), self._v.copy()
        self._publish()

    def _publish(self):
        for i, a in enumerate(AXES):
            setattr(self, f"delta_{a}", float(self._q[i]))
            setattr(self, f"v_{a}", float(self._v[i]))

    def do_step(self, current_time, step_size):
        h = step_size
        ft = np.array([getattr(self, f"Ft_{a}") for a in AXES])
        f_u = self.M * (self.e + np.hypot(self._q[0], self._q[1])) * self.omega_s**2
        unbalance = f_u * np.array([np.sin(self._theta), np.cos(self._theta), 0.0])
        external = np.array([self.F_x, self.F_y + self.M * self.g, self.F_z]) + unbalance
        q_a, v_a = (self._q_seen, self._v_seen) if self.lin_point == 1 else (self._q, self._v)
        if self.coupling == 0:
            a = (external - ft) / self.M
            q, v = self._q + self._v * h + 0.5 * a * h * h, self._v + a * h
        else:
            K = np.array([[getattr(self, f"kt_{a}{b}") for b in AXES] for a in AXES])
            C = np.diag([getattr(self, f"ct_{a}{a}") for a in AXES])
            # z = (q - q_a, v, 1): M v' = external - Ft - K (q - q_a) - C (v - v_a).
            A = np.zeros((7, 7))
            A[0:3, 3:6] = np.eye(3)
            A[3:6, 0:3] = -K / self.M
            A[3:6, 3:6] = -C / self.M
            A[3:6, 6] = (external - ft + C @ v_a) / self.M
            z = expm(A * h) @ np.concatenate([self._q - q_a, self._v, [1.0]])
            q, v = q_a + z[0:3], z[3:6]
        self._q_seen, self._v_seen = self._q, self._v
        self._q, self._v = q, v
        self._theta += self.omega_s * h
        self._publish()
        return True
