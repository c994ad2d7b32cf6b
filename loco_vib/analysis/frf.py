"""Frequency response functions between two DOFs (model.md eqs 30-31).

Two independent routes to the receptance H_ij(ω) = q_i/f_j (m/N, or rad/N·m for rotations):

* direct: solve (K − ω²M + iω(C + ΩG)) q = e_j at every frequency;
* modal superposition: the first-order form ẋ = A x + B f, x = (q, q̇), with right eigenvectors
  ψ_k and left eigenvectors χ_k (χ_kᴴ ψ_l = δ_kl), gives H(ω) = Σ_k (Cψ_k)(χ_kᴴ B)/(iω − λ_k).
  Keeping every state-space mode reproduces the direct solve to round-off; truncating to the N
  lowest modes (each conjugate pair counted once) gives the usual modal approximation.

Accelerance is −ω²·H (m/s² per N).
"""
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .linear import linearise


def parse_point(spec):
    """'wheel_left:z' → ('wheel_left', 'z'). Raises ValueError on a malformed spec."""
    if not isinstance(spec, str) or spec.count(':') != 1:
        raise ValueError(f'expected POINT:DOF (e.g. wheel_left:z), got {spec!r}')
    point, direction = (s.strip() for s in spec.split(':'))
    if not point or not direction:
        raise ValueError(f'expected POINT:DOF (e.g. wheel_left:z), got {spec!r}')
    return point, direction


def _omega(frequencies_hz):
    return 2.0 * np.pi * np.atleast_1d(np.asarray(frequencies_hz, float))


def _scale(H, w, accelerance):
    return -(w ** 2) * H if accelerance else H


def frf_direct(system, input_dof, output_dof, frequencies_hz, accelerance=False):
    """H_out,in(f) by direct solution of the dynamic stiffness, complex array like frequencies_hz.

    system: a LinearSystem (M, C, G, K, speed). Units m/N (receptance) or m/s²/N (accelerance).
    The assembled matrices are sparse (element blocks), so each frequency is one sparse LU
    (SuperLU, single-threaded) instead of a dense factorisation.
    """
    w = _omega(frequencies_hz)
    Ks, Ms = sp.csc_matrix(system.K), sp.csc_matrix(system.M)
    Ds = sp.csc_matrix(system.C + system.speed * system.G)
    rhs = np.zeros(system.ndof, complex)
    rhs[input_dof] = 1.0
    H = np.empty(len(w), complex)
    for k, wk in enumerate(w):
        Z = (Ks - wk ** 2 * Ms + 1j * wk * Ds).tocsc()
        H[k] = spla.splu(Z).solve(rhs)[output_dof]
    return _scale(H, w, accelerance)


@dataclass
class StateSpaceModes:
    """Eigen-decomposition of the first-order system, normalised so that χᴴψ = I."""
    eigenvalues: np.ndarray           # λ_k (rad/s), all 2n of them
    right: np.ndarray                 # ψ (2n × 2n), columns
    left: np.ndarray                  # χ (2n × 2n), columns, χ_kᴴ ψ_k = 1
    minv: np.ndarray                  # M⁻¹ (n × n)



def state_space_modes(system):
    """Right and left eigenvectors of A = [[0, I], [−M⁻¹K, −M⁻¹(C + ΩG)]] (bi-orthonormal)."""
    A, Minv = system.state_matrix()
    lam, vl, vr = sla.eig(A, left=True, right=True)
    # scipy's left vectors satisfy vlᴴ A = λ vlᴴ; scale each so that vl_kᴴ vr_k = 1
    norm = np.einsum('ij,ij->j', vl.conj(), vr)
    vl = vl / norm.conj()
    return StateSpaceModes(lam, vr, vl, Minv)


def _truncation(lam, modes):
    """Indices of the ``modes`` lowest modes by |λ|, each with its complex-conjugate partner."""
    reps = np.flatnonzero(lam.imag >= 0)
    reps = reps[np.argsort(np.abs(lam[reps]), kind='stable')][:modes]
    keep = list(reps)
    partners = np.flatnonzero(lam.imag < 0)
    for k in reps:
        if lam[k].imag > 0 and len(partners):
            keep.append(partners[np.argmin(np.abs(lam[partners] - np.conj(lam[k])))])
    return np.array(sorted(set(keep)), int)


def frf_modal(system, input_dof, output_dof, frequencies_hz, modes=None, accelerance=False, decomposition=None):
    """H_out,in(f) by modal superposition of the state-space modes.

    modes: None keeps all 2n state-space modes (exact); an integer N keeps the N lowest modes, a
    mode meaning a complex-conjugate pair (or one real, overdamped eigenvalue), ordered by |λ|.
    """
    ss = decomposition if decomposition is not None else state_space_modes(system)
    n = system.ndof
    w = _omega(frequencies_hz)
    lam = ss.eigenvalues
    keep = np.arange(len(lam))
    if modes is not None:
        keep = _truncation(lam, modes)
    b = ss.minv[:, input_dof]                     # B = [0; M⁻¹ e_j]
    residue_in = ss.left[n:, keep].conj().T @ b   # χ_kᴴ B
    residue_out = ss.right[output_dof, keep]      # C ψ_k, C = [e_iᵀ, 0]
    R = residue_out * residue_in
    H = (R[None, :] / (1j * w[:, None] - lam[keep][None, :])).sum(axis=1)
    return _scale(H, w, accelerance)


@dataclass
class FrfResult:
    frequencies_hz: np.ndarray
    modal: np.ndarray                 # complex, m/N (or m/s²/N with accelerance)
    direct: np.ndarray
    input_dof: int
    output_dof: int
    input_label: str
    output_label: str
    speed: float                      # motor speed, rad/s
    accelerance: bool
    modes: object                     # None (all) or the truncation count

    @property
    def units(self):
        return 'm/s²/N' if self.accelerance else 'm/N'

    def max_relative_difference(self):
        """max |H_modal − H_direct| / max |H_direct| over the frequency axis."""
        return float(np.max(np.abs(self.modal - self.direct)) / max(np.max(np.abs(self.direct)), 1e-300))


def compute_frf(model, speed, input_point, output_point, frequencies_hz, operating_point=None, modes=None,
                accelerance=False, system=None, decomposition=None):
    """FRF between two named points (``'wheel_left:z'`` or (point, direction)) at motor speed (rad/s).

    Both the modal superposition (optionally truncated to ``modes`` modes) and the direct solve.
    Raises KeyError for an unknown point or direction, ValueError for a malformed spec.
    system / decomposition: a LinearSystem at this speed and its state_space_modes, to reuse them
    across several FRFs.
    """
    ip = parse_point(input_point) if isinstance(input_point, str) else tuple(input_point)
    op_ = parse_point(output_point) if isinstance(output_point, str) else tuple(output_point)
    i_dof, o_dof = model.dof(*ip), model.dof(*op_)
    lin = system if system is not None else linearise(model, speed, operating_point)
    f = np.atleast_1d(np.asarray(frequencies_hz, float))
    Hm = frf_modal(lin, i_dof, o_dof, f, modes=modes, accelerance=accelerance, decomposition=decomposition)
    Hd = frf_direct(lin, i_dof, o_dof, f, accelerance=accelerance)
    return FrfResult(f, Hm, Hd, i_dof, o_dof, f'{ip[0]}:{ip[1]}', f'{op_[0]}:{op_[1]}', float(speed),
                     bool(accelerance), modes)
