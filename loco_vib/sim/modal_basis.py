"""Modal bases of the linearised transmission: a pseudo-modal reduction per static point, and the
complex modal basis at one motor speed built on it (issue 13).

The integrator (integrator.py, kernel.py) steps the linearised model in complex modal coordinates.
Its state matrix depends on the motor speed through the gyroscopic term Ω·G and the Kalker creep
damping (∝ 1/rolling speed), so every speed needs its own complex eigen-decomposition. Of the full
first-order system (2n = 528 states for the default model) that costs about 0.2 s of CPU.

Pseudo-modal method (as in rotordynamics codes, e.g. ROSS): per static point (torque), once, a real
speed-independent Ritz basis Φ (n × r) is built from

- the undamped modes of (K_tangent, M) below ``span_hz`` (REDUCTION_SPAN = 1.2 × the integrator's
  cutoff), and
- the static shapes K⁻¹·load of the residual channels B (so the contact compliance that the truncated
  modes carry is in the basis) and of unit loads on the creep-damped DOFs (the overdamped creep modes
  at low speed), M-orthogonalised against those modes,

re-diagonalised so that ΦᵀMΦ = I and ΦᵀKΦ = diag(ω²) (r = 153 for the default model, n = 264). The
speed-independent damping and G are projected once. At a speed, the reduced state matrix
[[0, I], [−diag(ω²), −Φᵀ(C(Ω) + Ω G)Φ]] (2r = 306 states) is decomposed instead of the full one: some
40 ms of CPU against 0.2 s, so bases are installed synchronously along a ramp (computed ahead on a
worker thread when the ramp lets the integrator predict them, sim/bases.py prefetch). The modes kept by the integrator (|λ| below the cutoff) agree with those of the full
system to 3e-6 of |λ| from standstill to 4500 rpm (test_modal_basis.py), and the static correction
uses the full flexibility BᵀK⁻¹B, so it is exact whatever the reduction. The basis also projects the
velocities of some channels (``velocity_channels``, Cv: the integrator's creep channels, whose residual
carries the creep damping between the basis speed and the true speed).
"""
import math

import numpy as np
import scipy.linalg

from .kernel_arrays import pack_kernel

REDUCTION_SPAN = 1.2          # undamped modes up to this multiple of the cutoff enter the Ritz basis
DEPENDENT_SHAPE = 1e-8        # a unit static shape keeping less M-norm² than this off the modes' span is in it


class PseudoModalReduction:
    """The real Ritz basis of one linearisation and the model's matrices projected onto it.

    M, K (n × n): mass (kg, kg·m²) and tangent stiffness (N/m, N·m/rad) at the static point; C0 the
    damping that does not depend on speed (N·s/m); G the gyroscopic matrix per rad/s of motor speed;
    speed_damping(Ω) → (n × n) the damping that does (creep); B (n × nc) the residual channels; out_dofs
    the DOFs whose accelerations are output; span_hz: undamped modes below this (Hz) enter the basis;
    shape_loads (n × k, default B): load patterns whose static shapes K⁻¹·load join it; regularised_dofs:
    DOFs given a tiny grounded spring for K⁻¹ (the free torsion of the drive line, as in the static solve).
    Attributes: Phi (n × r), omega2 (r,) rad²/s², the projections, fixed_damping = C0, and
    ``flexibility`` = BᵀK⁻¹B (nc × nc), the static correction's full compliance.
    Holds no mutable state after construction, so one object serves any number of simulators.
    """

    def __init__(self, M, K, C0, G, speed_damping, B, out_dofs, span_hz, shape_loads=None, regularised_dofs=()):
        Kreg = K.copy()
        for d in regularised_dofs:
            Kreg[d, d] += 1e-9 * np.abs(np.diag(K)).max()
        loads = B if shape_loads is None else shape_loads
        shapes = np.linalg.solve(Kreg, loads)
        self.flexibility = B.T @ np.linalg.solve(Kreg, B)
        w2, modes = scipy.linalg.eigh(K, M)
        modes = modes[:, np.sqrt(np.abs(w2)) < 2 * math.pi * span_hz]
        basis = self._with_static_shapes(modes, shapes, M) if loads.shape[1] else modes
        # Ritz step: diagonalise K on the span (the modes stay modes, the static shapes mix into Ritz vectors)
        omega2, Q = scipy.linalg.eigh(basis.T @ K @ basis, basis.T @ M @ basis)   # (M-orthonormal to round-off)
        self.Phi = np.ascontiguousarray(basis @ Q)                   # M-orthonormal: ΦᵀMΦ = I
        self.omega2 = omega2
        self._M, self._speed_damping = M, speed_damping
        self.fixed_damping = C0
        self.C0 = self.project(C0)
        self.G = self.project(G)
        self.B = self.Phi.T @ B                                      # (r, nc)
        self.out_shapes = np.ascontiguousarray(self.Phi[out_dofs])   # (no, r)

    @staticmethod
    def _with_static_shapes(modes, shapes, M):
        """[modes, shapes] with the shapes M-orthogonalised against the modes and M-orthonormalised among
        themselves. Each shape is normalised after a first pass (a shape can be mostly rigid-body motion,
        which the modes hold), then orthogonalised again; directions left with an M-norm² below
        DEPENDENT_SHAPE are in the span already and dropped (with every mode in the basis, all are)."""
        def orthogonal(v):
            return v - modes @ (modes.T @ (M @ v))
        shapes = orthogonal(shapes)
        shapes = orthogonal(shapes / np.sqrt(np.einsum('ij,ij->j', shapes, M @ shapes)))
        mu, U = np.linalg.eigh(shapes.T @ M @ shapes)
        keep = mu > DEPENDENT_SHAPE
        return np.hstack([modes, shapes @ (U[:, keep] / np.sqrt(mu[keep]))])

    @property
    def size(self):
        """r, the number of Ritz vectors."""
        return self.Phi.shape[1]

    def project(self, A):
        """ΦᵀAΦ (r × r) of an n × n matrix."""
        return self.Phi.T @ A @ self.Phi

    def damping(self, speed):
        """Reduced damping Φᵀ(C0 + C(Ω) + Ω G)Φ (r × r) at motor speed ``speed`` (rad/s)."""
        return self.C0 + self.project(self._speed_damping(speed)) + speed * self.G

    def to_physical(self, x):
        """Physical state [q; q̇] (2n) of a reduced state [η; η̇] (2r)."""
        r = self.size
        return np.concatenate([self.Phi @ x[:r], self.Phi @ x[r:]])

    def from_physical(self, X):
        """Reduced state [η; η̇] of a physical state (the M-orthogonal projection ΦᵀM)."""
        n = self.Phi.shape[0]
        P = self.Phi.T @ self._M
        return np.concatenate([P @ X[:n], P @ X[n:]])


def _left_rows(lam, Psi, keep):
    """Rows ``keep`` of Psi⁻¹ for the eigenvectors Psi of a real matrix, by a real solve (a quarter of the
    complex one's work): the real basis [Re ψ, Im ψ] of each conjugate pair (LAPACK returns them adjacent,
    positive imaginary part first) has the rows R_re, R_im in its inverse, and the row of ψ is (R_re − i R_im)/2."""
    pair = np.abs(lam.imag) > 1e-9
    first = pair & (lam.imag > 0)
    if not np.array_equal(np.flatnonzero(pair), np.sort(np.r_[np.flatnonzero(first), np.flatnonzero(first) + 1])):
        raise ValueError('eigenvalues not in conjugate pairs')           # never with LAPACK's dgeev
    V = Psi.real.copy()
    second = np.flatnonzero(first) + 1
    V[:, second] = Psi[:, np.flatnonzero(first)].imag
    rows = np.flatnonzero(keep)
    want = np.r_[rows, rows[first[rows]] + 1]                          # kept columns and their imaginary partners
    R = scipy.linalg.solve(V.T, np.eye(len(lam))[:, want], check_finite=False).T
    out = R[:len(rows)].astype(complex)
    out[first[rows]] = 0.5 * (R[:len(rows)][first[rows]] - 1j * R[len(rows):])
    return out


def complex_modal_basis(red, speed, cutoff_hz, step_s, order, state_channels, precision='float32',
                        static_correction=True, mesh_channel=None, mesh_subnodes=0, fine_divisor=2,
                        velocity_channels=()):
    """The integrator's basis at motor speed ``speed`` (rad/s) on the reduction ``red``.

    Complex modes of the reduced first-order system with |λ| < 2π·cutoff_hz (one of each conjugate
    pair; real ones once), exponential Adams weights of ``order`` (and 2) for internal steps of
    ``step_s`` seconds, and the channel and output matrices. Returns a dict: speed, lam, L (nm × nc), Psi
    (2r × nm) and Li (nm × 2r) in reduced coordinates with the modal weights w, the reduction, static_state
    (2r × nc: the reduced state [η; η̇] per unit channel residual that the kept modes hold at rest, zeros
    without the static correction: the rest of the static response is the correction's), and
    ``kernel`` / ``kernel_fine``: the arrays advance_block takes (kernel_arrays.pack_kernel) for steps of
    ``step_s`` and ``step_s / fine_divisor``; mesh_channel, mesh_subnodes: the mesh split (pack_kernel);
    velocity_channels: the channels (indices into B's columns) whose velocities the kernel reads (Cv, the
    creep channels of advance_block).
    """
    r, nc = red.size, red.B.shape[1]
    A = np.zeros((2 * r, 2 * r))
    A[:r, r:] = np.eye(r)
    A[r:, :r] = -np.diag(red.omega2)
    A[r:, r:] = -red.damping(speed)
    lam, Psi = np.linalg.eig(A)
    keep = (lam.imag >= -1e-9) & (np.abs(lam) < 2 * math.pi * cutoff_hz)
    lam_k, Psi_k = lam[keep], Psi[:, keep]
    Li = _left_rows(lam, Psi, keep)
    # real eigenvalues count once, complex pairs twice (the conjugate is implied)
    w = np.where(np.abs(lam_k.imag) > 1e-9, 2.0, 1.0)
    L = Li[:, r:] @ red.B                                          # (nm, nc): ΦᵀB enters the velocity rows
    Cy = (red.B.T @ Psi_k[:r, :]) * w                              # (nc, nm)
    V_out = (red.out_shapes @ Psi_k[r:, :]) * w                    # (no, nm) output velocities
    Cv = (red.B[:, list(velocity_channels)].T @ Psi_k[r:, :]) * w     # (nv, nm) channel velocities
    Ca = V_out * lam_k
    Da = np.real(V_out @ L)
    Dy = np.zeros((nc, nc))
    static_state = np.zeros((2 * r, nc))
    if static_correction:
        nz = np.abs(lam_k) > 1e-6
        Dy = red.flexibility - np.real((Cy[:, nz] / (-lam_k[nz])) @ L[nz, :])
        # the kept modes' quasi-static state per unit channel residual, Re Σ ψ w (−L/λ): Dy is the full static
        # compliance less its channel rows; a mode entering the kept set at a re-basing takes over its share
        static_state = np.real((Psi_k[:, nz] * w[nz]) @ (L[nz, :] / -lam_k[nz, None]))
    ny = state_channels

    def pack(h):
        return pack_kernel(lam_k, h, order, L, Cy[:ny], Dy[:ny], Ca, Da, precision, mesh_channel, mesh_subnodes, Cv)
    return dict(speed=speed, lam=lam_k, L=L, Psi=Psi_k, w=w, Li=Li, reduction=red, static_state=static_state,
                kernel=pack(step_s), kernel_fine=pack(step_s / fine_divisor))
