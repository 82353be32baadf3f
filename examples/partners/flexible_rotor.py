"""A flexible rotor: a steel shaft of 4 Euler-Bernoulli beam elements (bending in both
lateral planes, axial as a rod) with a disk at its middle node and a bearing journal at
each end node (A at z = 0, B at z = L), for two sabb_element.fmu bearings. Node dofs
(u_x, du_x/dz, u_y, du_y/dz, u_z); consistent mass, Rayleigh damping beta*K.

Each journal receives -Ft of its bearing. The bearing force is linearised over the step
with the element's kt_ij and ct_ij outputs, Ft + K_b*(q - q_a) + C_b*(v - v_a), where q_a
is the journal state the element last saw (lin_point as in rigid_rotor.py), and the whole
rotor is integrated by Newmark's average-acceleration rule (implicit, unconditionally
stable) in substeps of at most max_substep. It starts from the static deflection of the
shaft under gravity and the disk load with its journals held at delta0_y."""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

AXES = "xyz"
BEARINGS = "AB"
N_ELEMENTS = 4
DOFS_PER_NODE = 5


def beam_matrices(length, diameter, modulus, density, n_elements):
    area = np.pi * diameter**2 / 4
    inertia = np.pi * diameter**4 / 64
    l = length / n_elements
    n = (n_elements + 1) * DOFS_PER_NODE
    K, M = np.zeros((n, n)), np.zeros((n, n))
    kb = modulus * inertia / l**3 * np.array(
        [[12, 6 * l, -12, 6 * l], [6 * l, 4 * l * l, -6 * l, 2 * l * l], [-12, -6 * l, 12, -6 * l],
         [6 * l, 2 * l * l, -6 * l, 4 * l * l]])
    mb = density * area * l / 420 * np.array(
        [[156, 22 * l, 54, -13 * l], [22 * l, 4 * l * l, 13 * l, -3 * l * l], [54, 13 * l, 156, -22 * l],
         [-13 * l, -3 * l * l, -22 * l, 4 * l * l]])
    ka = modulus * area / l * np.array([[1, -1], [-1, 1]])
    ma = density * area * l / 6 * np.array([[2, 1], [1, 2]])
    for e in range(n_elements):
        a, b = e * DOFS_PER_NODE, (e + 1) * DOFS_PER_NODE
        for plane in (0, 2):  # (u_x, du_x/dz) and (u_y, du_y/dz)
            idx = [a + plane, a + plane + 1, b + plane, b + plane + 1]
            K[np.ix_(idx, idx)] += kb
            M[np.ix_(idx, idx)] += mb
        idx = [a + 4, b + 4]
        K[np.ix_(idx, idx)] += ka
        M[np.ix_(idx, idx)] += ma
    return K, M


class flexible_rotor(Fmi2Slave):
    author = "SABB developers"
    description = "Flexible shaft (4 beam elements) with a disk, on two sabb_element bearings"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.length, self.diameter, self.modulus, self.density = 0.6, 0.03, 2.1e11, 7850.0
        self.disk_mass, self.disk_load_y, self.g, self.beta = 5.0, 2000.0, 9.81, 1e-5
        self.delta0_y, self.max_substep, self.lin_point = 11e-6, 1e-4, 1
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, text in [("length", "Shaft length (m)"), ("diameter", "Shaft diameter (m)"),
                           ("modulus", "Young's modulus (Pa)"), ("density", "Density (kg/m3)"),
                           ("disk_mass", "Disk mass at the middle node (kg)"), ("disk_load_y", "Load on the disk along +y (N)"),
                           ("g", "Gravity along +y (m/s2)"), ("beta", "Rayleigh stiffness damping (s)"),
                           ("delta0_y", "Initial journal displacement along y (m)"), ("max_substep", "Largest Newmark step (s)")]:
            self.register_variable(Real(name, description=text, **fixed))
        self.register_variable(Integer("lin_point", description="0 Gauss-Seidel master, 1 Jacobi master", **fixed))
        for j in BEARINGS:
            for a in AXES:
                setattr(self, f"delta_{j}_{a}", 0.0)
                setattr(self, f"v_{j}_{a}", 0.0)
                setattr(self, f"Ft_{j}_{a}", 0.0)
                setattr(self, f"ct_{j}_{a}{a}", 0.0)
                for b in AXES:
                    setattr(self, f"kt_{j}_{a}{b}", 0.0)
        for j in BEARINGS:
            for a in AXES:
                self.register_variable(Real(f"delta_{j}_{a}", causality=Fmi2Causality.output, description=f"Journal {j} displacement (m)"))
            for a in AXES:
                self.register_variable(Real(f"v_{j}_{a}", causality=Fmi2Causality.output, description=f"Journal {j} velocity (m/s)"))
        self.disk_x = self.disk_y = 0.0
        self.register_variable(Real("disk_x", causality=Fmi2Causality.output, description="Disk displacement x (m)"))
        self.register_variable(Real("disk_y", causality=Fmi2Causality.output, description="Disk displacement y (m)"))
        for j in BEARINGS:
            for a in AXES:
                self.register_variable(Real(f"Ft_{j}_{a}", causality=Fmi2Causality.input, description=f"Bearing {j} force Ft (N)"))
            for a in AXES:
                for b in AXES:
                    self.register_variable(Real(f"kt_{j}_{a}{b}", causality=Fmi2Causality.input, description=f"Bearing {j} dFt/d(delta)"))
            for a in AXES:
                self.register_variable(Real(f"ct_{j}_{a}{a}", causality=Fmi2Causality.input, description=f"Bearing {j} dFt/dv"))

    def _journal_dofs(self, j):
        node = 0 if j == "A" else N_ELEMENTS
        base = node * DOFS_PER_NODE
        return [base, base + 2, base + 4]

    def enter_initialization_mode(self):
        # The outputs are valid during initialization: masters transfer them then.
        self._start()

    def exit_initialization_mode(self):
        # Parameters may have been set in initialization mode.
        self._start()

    def _start(self):
        K, M = beam_matrices(self.length, self.diameter, self.modulus, self.density, N_ELEMENTS)
        disk = (N_ELEMENTS // 2) * DOFS_PER_NODE
        for d in (0, 2, 4):
            M[disk + d, disk + d] += self.disk_mass
        self._K, self._M, self._C = K, M, self.beta * K
        gravity = np.zeros(len(K))
        gravity[2::DOFS_PER_NODE] = self.g
        self._f = M @ gravity
        self._f[disk + 2] += self.disk_load_y
        # Static deflection with both journals held at (0, delta0_y, 0).
        held = self._journal_dofs("A") + self._journal_dofs("B")
        free = [i for i in range(len(K)) if i not in held]
        u = np.zeros(len(K))
        for j in BEARINGS:
            u[self._journal_dofs(j)[1]] = self.delta0_y
        u[free] = np.linalg.solve(K[np.ix_(free, free)], self._f[free] - K[np.ix_(free, held)] @ u[held])
        self._u, self._v, self._a = u, np.zeros(len(K)), np.zeros(len(K))
        self._seen = (u.copy(), self._v.copy())
        self._publish()

    def _publish(self):
        for j in BEARINGS:
            for a, dof in zip(AXES, self._journal_dofs(j)):
                setattr(self, f"delta_{j}_{a}", float(self._u[dof]))
                setattr(self, f"v_{j}_{a}", float(self._v[dof]))
        disk = (N_ELEMENTS // 2) * DOFS_PER_NODE
        self.disk_x, self.disk_y = float(self._u[disk]), float(self._u[disk + 2])

    def do_step(self, current_time, step_size):
        n = len(self._K)
        u_a, v_a = self._seen if self.lin_point == 1 else (self._u, self._v)
        K, C = self._K.copy(), self._C.copy()
        f0 = self._f.copy()
        for j in BEARINGS:
            dofs = self._journal_dofs(j)
            Kb = np.array([[getattr(self, f"kt_{j}_{a}{b}") for b in AXES] for a in AXES])
            Cb = np.diag([getattr(self, f"ct_{j}_{a}{a}") for a in AXES])
            ft = np.array([getattr(self, f"Ft_{j}_{a}") for a in AXES])
            K[np.ix_(dofs, dofs)] += Kb
            C[np.ix_(dofs, dofs)] += Cb
            # -[Ft + Kb (q - q_a) + Cb (v - v_a)] = -Ft + Kb q_a + Cb v_a - Kb q - Cb v
            f0[dofs] += -ft + Kb @ u_a[dofs] + Cb @ v_a[dofs]
        substeps = max(1, int(np.ceil(step_size / self.max_substep - 1e-9)))
        h = step_size / substeps
        u, v = self._u.copy(), self._v.copy()
        a = np.linalg.solve(self._M, f0 - C @ v - K @ u)
        effective = self._M + 0.5 * h * C + 0.25 * h * h * K
        for _ in range(substeps):
            rhs = f0 - C @ (v + 0.5 * h * a) - K @ (u + h * v + 0.25 * h * h * a)
            a_new = np.linalg.solve(effective, rhs)
            u = u + h * v + 0.25 * h * h * (a + a_new)
            v = v + 0.5 * h * (a + a_new)
            a = a_new
        self._seen = (self._u, self._v)
        self._u, self._v, self._a = u, v, a
        self._publish()
        return True
