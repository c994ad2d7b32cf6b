"""The pseudo-modal reduction and the complex modal bases built on it (loco_vib.sim.modal_basis, issue 13).

References: the eigenvalues of the full first-order system (2n states, numpy's eigvals of the unreduced
state matrix), and the simulator stepped on a reduction that spans every mode (r = n: the unreduced
method the integrator used before)."""
import math

import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator

FULL_SPAN = 1e9                     # every undamped mode in the basis: no reduction


@pytest.fixture(scope='module')
def sim():
    return TransmissionSimulator(load_config(default_config_path()), seed=5)


def _full_eigenvalues(sim, red, speed):
    """Eigenvalues below the cutoff of the unreduced state matrix [[0, I], [−M⁻¹K, −M⁻¹(C + ΩG)]]."""
    m = sim.model
    n = m.ndof
    Minv = np.linalg.inv(m.M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ sim._op.K_tangent
    A[n:, n:] = -Minv @ (red.fixed_damping + m.creep_damping(speed) + speed * m.G)
    lam = np.linalg.eigvals(A)
    return lam[(lam.imag >= -1e-9) & (np.abs(lam) < 2 * math.pi * sim.cutoff_hz)]


def test_ritz_basis_is_m_orthonormal_diagonalises_k_and_holds_the_static_shapes(sim):
    red = sim._basis['reduction']
    m = sim.model
    assert red.size < m.ndof
    np.testing.assert_allclose(red.Phi.T @ m.M @ red.Phi, np.eye(red.size), atol=1e-9)
    Kr = red.Phi.T @ sim._op.K_tangent @ red.Phi
    scale = np.abs(red.omega2).max()
    np.testing.assert_allclose(Kr, np.diag(red.omega2), atol=1e-9 * scale)
    # the static shapes of the residual channels lie in the span (the part the truncated modes carry)
    Kreg = sim._op.K_tangent.copy()
    for d in m.torque_output_dofs:
        Kreg[d, d] += 1e-9 * np.abs(np.diag(Kreg)).max()
    S = np.linalg.solve(Kreg, sim.B)
    outside = S - red.Phi @ (red.Phi.T @ (m.M @ S))
    assert np.linalg.norm(outside) < 1e-6 * np.linalg.norm(S)


@pytest.mark.parametrize('rpm', [0.0, 60.0, 3200.0, 4500.0])
def test_kept_modes_match_the_full_system_at_any_speed(sim, rpm):
    """The reduction is built once per static point; its bases at standstill, crawling, cruise and top speed
    keep the modes of the unreduced system (frequency and damping) to 1e-4 of |λ|, most to 1e-7 (measured
    3e-6, median 1e-9)."""
    speed = rpm * math.pi / 30
    red = sim._basis['reduction']
    lam_r = sim._compute_basis(red, speed)['lam']
    lam_f = _full_eigenvalues(sim, red, speed)
    assert len(lam_r) == len(lam_f)
    err = np.array([np.min(np.abs(lam_r - x)) / max(abs(x), 1.0) for x in lam_f])
    assert err.max() < 1e-4 and np.median(err) < 1e-7, (err.max(), np.median(err))


@pytest.mark.parametrize('rpm', [60.0, 3200.0])
def test_reduced_simulator_gives_the_unreduced_samples(rpm):
    """Time signals on the reduction against the same simulator on a basis of all modes (the former method),
    20 ms with random force: every acceleration to 1e-2 relative RMS, the integrator's error budget against
    the independent reference. Measured with the default step (one 50 µs step per sample, issue 16):
    4.3e-3 at 60 rpm (a wheel channel; 2.6e-4 with 2 substeps: the modes near the cutoff, where the
    reduction is least exact, weigh more at the longer step), 3.3e-5 at 3200 rpm."""
    cfg = load_config(default_config_path())
    out = []
    for span in (None, FULL_SPAN):
        kw = {} if span is None else {'reduction_span': span}
        s = TransmissionSimulator(cfg, seed=5, precision='float64', **kw)
        s.apply_settings(s.settings.updated(speed_rpm=rpm))
        s.reset()
        blk = s.step_block(400)
        out.append((np.hstack([blk.accel[p] for p in s.points]), s._basis['reduction'].size))
    (x, r), (x_full, r_full) = out
    assert r < r_full == s.model.ndof
    err = np.sqrt(np.mean((x - x_full) ** 2, axis=0)) / np.sqrt(np.mean(x_full ** 2, axis=0))
    assert err.max() < 1e-2, err
