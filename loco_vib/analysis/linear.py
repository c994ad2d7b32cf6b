"""The linearised system at an operating point: M, C(Ω), G, K_t as one value."""
from dataclasses import dataclass

import numpy as np

from ..model.static import solve_static


@dataclass
class LinearSystem:
    M: np.ndarray
    C: np.ndarray                     # damping incl. Rayleigh, contacts, mesh, creep at this speed (N·s/m)
    G: np.ndarray                     # gyroscopic per rad/s of motor speed
    K: np.ndarray                     # tangent stiffness at the operating point (N/m)
    speed: float                      # motor speed, rad/s

    @property
    def ndof(self):
        return self.M.shape[0]

    def state_matrix(self):
        """A of ẋ = A x + B f, x = (q, q̇)."""
        n = self.ndof
        Minv = np.linalg.inv(self.M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ self.K
        A[n:, n:] = -Minv @ (self.C + self.speed * self.G)
        return A, Minv


def linearise(model, speed, operating_point=None, torque=None):
    """LinearSystem at motor speed ``speed`` (rad/s): contacts and mean mesh stiffness linearised."""
    op = operating_point if operating_point is not None else solve_static(model, torque=torque)
    K = op.K_tangent
    _, C_mesh = model.mesh_matrices()
    alpha, beta = model.rayleigh_coefficients(K)
    C = alpha * model.M + beta * K + model.C_fixed + C_mesh + model.creep_damping(speed)
    return LinearSystem(model.M, C, model.G, K, speed)
