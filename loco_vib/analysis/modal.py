"""Modal analysis of the linearised rotor system through the first-order form (model.md eq 26-29)."""
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .linear import linearise

RIGID_BODY_HZ = 0.5


@dataclass
class Mode:
    frequency_hz: float               # damped natural frequency
    damping_ratio: float
    kind: str                         # bending | torsional | axial | coupled
    whirl: str                        # forward | backward | none
    eigenvalue: complex               # rad/s
    shape: np.ndarray                 # complex displacement shape (ndof,)
    energy: dict                      # fraction of kinetic energy per DOF family
    family: str = 'rotor'             # rotor | suspension: where the strain energy sits (see strain_energy_split)
    strain_energy: dict = None        # fraction of strain energy: shafts, mesh, bearings, wheel_rail, suspension


def _dof_families(model):
    """Indices per family over all 6-DOF blocks: axial u_x, torsion θ_x, bending (u_y, u_z, θ_y, θ_z)."""
    n = model.ndof
    base = np.arange(0, n, 6)
    return {'axial': base, 'torsional': base + 3,
            'bending': np.sort(np.concatenate([base + 1, base + 2, base + 4, base + 5]))}


def classify_kind(model, shape, threshold=0.75):
    Mphi = model.M @ shape
    e = np.real(np.conj(shape) * Mphi)
    total = max(e.sum(), 1e-300)
    fam = {k: float(e[idx].sum() / total) for k, idx in _dof_families(model).items()}
    best = max(fam, key=fam.get)
    return (best if fam[best] >= threshold else 'coupled'), fam


def strain_energy_split(model, op, shape):
    """Fractions of the mode's strain energy in shafts, mesh, bearings, wheel-rail contacts, suspension.

    A mode is of the ``rotor`` family when shafts + mesh + bearings hold most of it (the elastic
    modes of the transmission), ``suspension`` when the wheel-rail Hertz springs and the primary
    suspension do (the wheelset moving nearly rigidly on its contacts).
    """
    phi = np.real(shape)
    if np.linalg.norm(np.imag(shape)) > np.linalg.norm(phi):
        phi = np.imag(shape)
    Ksh = model.K - model.K_supports
    e = {'shafts': float(phi @ Ksh @ phi), 'suspension': float(phi @ model.K_supports @ phi)}
    e['mesh'] = float(sum(m.stiffness.mean * (m.A @ phi) ** 2 for m in model.meshes))
    eb = 0.0
    for bc in model.bearings:
        d = phi[bc.inner_dofs] - (phi[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
        eb += float(d @ op.bearing_stiffness[bc.name] @ d)
    e['bearings'] = eb
    e['wheel_rail'] = float(sum(op.wheel_stiffness[w.name] * phi[w.wheel_dofs[2]] ** 2 for w in model.wheel_rail))
    total = max(sum(e.values()), 1e-300)
    return {k: v / total for k, v in e.items()}


def classify_whirl(model, shape, threshold=0.2):
    """Forward/backward with respect to each shaft's own spin, from the orbits of the shaft nodes.

    An orbit u_y = Re(V e^{iωt}), u_z = Re(W e^{iωt}) turns from +y towards +z (positive about x)
    when Im(V·conj(W)) > 0; it is forward when that agrees with the shaft's spin direction.
    """
    signed, total = 0.0, 0.0
    for sn in model.shafts.values():
        if sn.speed_ratio == 0:
            continue
        idx = np.arange(sn.first_dof, sn.first_dof + 6 * len(sn.x), 6)
        V, W = shape[idx + 1], shape[idx + 2]
        signed += np.sign(sn.speed_ratio) * np.sum(np.imag(V * np.conj(W)))
        total += np.sum(np.abs(V) ** 2 + np.abs(W) ** 2) / 2.0
    if total <= 1e-300 or abs(signed) < threshold * total:
        return 'none'
    return 'forward' if signed > 0 else 'backward'


def modal_analysis(model, speed, count=None, operating_point=None, include_rigid=False, system=None,
                   family=None):
    """Damped modes at motor speed ``speed`` (rad/s), sorted by frequency.

    Underdamped modes only (complex-conjugate pairs, positive imaginary part); modes under 0.5 Hz
    (rigid-body and creep-dominated motions) are left out unless ``include_rigid``.
    """
    from ..model.static import solve_static
    op = operating_point if operating_point is not None else solve_static(model)
    lin = system if system is not None else linearise(model, speed, op)
    A, _ = lin.state_matrix()
    lam, vec = sla.eig(A)
    n = lin.ndof
    keep = lam.imag > 1e-9
    lam, vec = lam[keep], vec[:, keep]
    order = np.argsort(lam.imag)
    modes = []
    for k in order:
        f = lam[k].imag / (2 * np.pi)
        if f < RIGID_BODY_HZ and not include_rigid:
            continue
        shape = vec[:n, k]
        j = np.argmax(np.abs(shape))
        shape = shape / shape[j]
        kind, fam = classify_kind(model, shape)
        whirl = classify_whirl(model, shape) if kind in ('bending', 'coupled') else 'none'
        split = strain_energy_split(model, op, shape)
        fam_name = 'rotor' if split['shafts'] + split['mesh'] + split['bearings'] >= 0.5 else 'suspension'
        if family is not None and fam_name != family:
            continue
        modes.append(Mode(frequency_hz=float(f), damping_ratio=float(-lam[k].real / abs(lam[k])), kind=kind,
                          whirl=whirl, eigenvalue=complex(lam[k]), shape=shape, energy=fam, family=fam_name,
                          strain_energy=split))
        if count is not None and len(modes) >= count:
            break
    return modes


def undamped_frequencies(M, K):
    """Natural frequencies (Hz) of M q̈ + K q = 0 (symmetric), all of them, ascending."""
    w2 = sla.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
