"""The integrator's step machinery of issue 16 against independent references: the sub-node weights of the
mesh split (scipy quadrature of the exponential integral), the rollers' δ^(1/9) carried by Newton steps (the
exact law), the adaptive fine step (the same run at the fine step throughout)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.kernel import residual, residual_into
from loco_vib.sim.kernel_arrays import subnode_weights


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


@pytest.mark.parametrize('subnodes', [2, 4])
def test_subnode_weights_integrate_piecewise_quadratics_exactly(subnodes):
    """Σ_i W_i f(s_i) = ∫_0^h e^{λ(h−s)} f(s) ds for f quadratic on each panel (here one quadratic), by quad."""
    h = 5e-5
    lam = np.array([-30.0 + 2j * math.pi * 900.0, -400.0 + 2j * math.pi * 9500.0, -1e4 + 0j])
    W = subnode_weights(lam, h, subnodes)
    s = np.arange(subnodes + 1) * h / subnodes
    f = lambda t: 1.0 - 3e4 * t + 7e8 * t * t          # noqa: E731
    for m, la in enumerate(lam):
        re = quad(lambda t: (np.exp(la * (h - t)) * f(t)).real, 0.0, h, epsabs=0, epsrel=1e-12)[0]
        im = quad(lambda t: (np.exp(la * (h - t)) * f(t)).imag, 0.0, h, epsabs=0, epsrel=1e-12)[0]
        got = W[:, m] @ f(s)
        assert abs(got - (re + 1j * im)) <= 1e-9 * abs(re + 1j * im)


def test_subnode_weights_refuse_a_count_that_is_not_whole_panels():
    with pytest.raises(ValueError, match='mesh_subnodes: 3'):
        subnode_weights(np.array([-1.0 + 0j]), 1e-4, 3)


def test_roller_roots_from_the_last_step_give_the_exact_contact_law(cfg):
    """The residual with each roller's δ^(1/9) started from a nearby state (the previous step) equals the
    residual with the exact δ·exp(ln δ / 9) (residual(): no start, every roller exact), to 1e-9 of the static
    bearing forces (the residual is the small difference of forces of that size);
    a start far away (an impact) falls back to the exact law."""
    sim = TransmissionSimulator(cfg, seed=2)
    theta, omega, rail, frand = sim._grid(4)
    p = sim._params
    nc = sim.B.shape[1]
    rng = np.random.default_rng(7)
    y0 = np.zeros(nc)
    y0[:20] = rng.normal(0.0, 2e-7, 20)                       # bearing channels moved by a fraction of a micron
    scratch = np.empty((2, p[6].shape[2]))
    for step, dy in ((1, 1e-8), (2, 3e-6)):                   # a small step and an impact-like jump
        root = np.zeros((p[0].shape[0], 2, p[6].shape[2]))
        r0 = np.zeros(nc)
        residual_into(y0, 0, theta, omega, rail, frand, *p, r0, np.zeros(sim._n_forces), scratch, root)
        assert np.count_nonzero(root) > 40                    # the loaded rollers kept their roots
        y1 = y0.copy()
        y1[:20] += rng.normal(0.0, dy, 20)
        r_newton = np.zeros(nc)
        residual_into(y1, step, theta, omega, rail, frand, *p, r_newton, np.zeros(sim._n_forces), scratch, root)
        r_exact = np.zeros(nc)
        residual(y1, step, theta, omega, rail, frand, *p, r_exact, np.zeros(sim._n_forces))
        scale = np.abs(p[0][:, 13:18]).max()                 # the bearings' static forces (N): the law's scale
        np.testing.assert_allclose(r_newton, r_exact, rtol=0, atol=1e-9 * scale)


def test_a_rattling_block_is_redone_at_the_fine_step_and_the_normal_step_returns(cfg):
    """Teeth apart (20 N·m with 0.1 mm backlash) switch to the fine step: the block then equals a simulator
    run at the fine step throughout (substeps = 2, not adaptive), and back at full torque the normal step
    returns."""
    import copy
    c = copy.deepcopy(cfg)
    c.meshes[0].backlash = 1e-4
    sims = []
    for substeps in (1, 2):
        s = TransmissionSimulator(c, seed=5, substeps=substeps, adaptive_step=substeps == 1)
        s.apply_settings(s.settings.updated(torque_nm=20.0))
        s.reset()
        sims.append(s)
    adaptive, fine = sims
    a = adaptive.step_block(200)
    assert adaptive._fine and adaptive._order_state[1] > 0
    # the first block was redone at half the step from the same start: the fine simulator's step
    b = fine.step_block(200)
    np.testing.assert_array_equal(a.accel['wheel_left'], b.accel['wheel_left'])
    adaptive.apply_settings(adaptive.settings.updated(torque_nm=2000.0))
    fine_blocks = []
    for _ in range(16):                        # the new static point is installed after basis_lead_s (0.4 s)
        adaptive.step_block(1000)
        fine_blocks.append(adaptive._fine)
    assert fine_blocks[0] and not any(fine_blocks[-4:])
