"""Why no physical choice of the assumed values reproduces Table 1: the axle's bending sits in its gap.

Table 1 (rad/s reading) lists 85.94 Hz and then 149.45 Hz, nothing between. With each of its values
allowed 5 %, a ``rotor``-family mode between 1.05 × 85.94 = 90.24 Hz and 0.95 × 149.45 = 141.97 Hz
(``GAP_HZ``) rules the match out: it fits none of the five slots, and if it is not among the first
five, modes 4 and 5 lie below it. The wheelset's first bending in the horizontal plane (the axle and
its wheels swinging along the track) is a rotor mode, and at the calibrated point it sits in the gap.

This module searches the calibration's own parameters and ranges
(:data:`loco_vib.analysis.calibration.PARAMETERS`, the box mass tied to the bearing resonance as in
the fit, points whose tied mass leaves its range rejected) for a point with the gap empty:
a Latin-hypercube sample of the whole box; the lowest and highest axle horizontal bending
(L-BFGS-B from the sample's extremes); and the least intrusion of any rotor mode into the gap
(:func:`gap_intrusion`, Powell from the sample's best point); and, with ``--global-fit``, a fit of all
five modes at equal weight by differential evolution (:func:`global_fit`). It is a numerical search of a
19-dimensional box, not a proof. Run it with ``make table1-gap``
(``python -m loco_vib.analysis.table1_gap``).
"""
import argparse
import math
import sys

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from ..config import default_config_path, load_config
from ..model.static import StaticConvergenceError
from .calibration import (BOX_MASS_RANGE, PARAMETERS, TABLE1_HZ, TABLE1_MOTOR_SPEED, apply, box_mass,
                          box_mass_wall, rotor_frequencies)
from .modal import modal_analysis

TOLERANCE = 0.05                                                   # the "within 5 %"
GAP_HZ = (TABLE1_HZ[2] * (1 + TOLERANCE), TABLE1_HZ[3] * (1 - TOLERANCE))   # 90.24 … 141.97 Hz
SEARCH_HZ = (60.0, 250.0)             # where the first horizontal bending is looked for


def axle_horizontal_bending(model, modes):
    """The axle's first horizontal bending among ``modes``: the mode in ``SEARCH_HZ`` whose axle u_y shape
    is most like a free-free first bending (ends against the middle), weighted by the share of the kinetic
    energy in those u_y.

    The template is cos(2π(x − L/2)/L) along the axle (+1 mid-span, −1 at the ends, nodes near L/4 and 3L/4,
    where the free-free beam has them at 0.22 L and 0.78 L); the likeness is the modal assurance criterion
    |tᵀu|² / (|t|²|u|²). Returns None when no mode in the band has u_y motion of the axle."""
    axle = model.shafts['axle']
    x = np.asarray(axle.x)
    uy_dofs = axle.first_dof + 6 * np.arange(len(x)) + 1
    template = np.cos(2 * np.pi * (x - x[-1] / 2) / x[-1])
    best, best_score = None, 0.0
    for mode in modes:
        if not SEARCH_HZ[0] <= mode.frequency_hz <= SEARCH_HZ[1]:
            continue
        ke = np.real(np.conj(mode.shape) * (model.M @ mode.shape))
        share = ke[uy_dofs].sum() / max(ke.sum(), 1e-300)
        v = mode.shape[uy_dofs]
        u = np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))     # turned real at its largest entry
        mac = (template @ u) ** 2 / max((template @ template) * (u @ u), 1e-300)
        if share * mac > best_score:
            best, best_score = mode, share * mac
    return best


def gap_intrusion(frequencies_hz):
    """How far rotor modes reach into ``GAP_HZ``: Σ ln(min(f/90.24, 141.97/f)) over the frequencies (Hz) inside
    it; 0 when none is, so a point that can reproduce Table 1 has 0."""
    lo, hi = GAP_HZ
    return sum(math.log(min(f / lo, hi / f)) for f in frequencies_hz if lo < f < hi)


def evaluate(cfg, values):
    """At one set of parameter values: (axle horizontal bending Hz, tied box mass kg, rotor-family modes Hz)."""
    c, model, op = apply(cfg, values)
    modes = modal_analysis(model, TABLE1_MOTOR_SPEED, count=16, operating_point=op)
    bend = axle_horizontal_bending(model, modes)
    rotor = [m.frequency_hz for m in modes if m.family == 'rotor']
    return (bend.frequency_hz if bend is not None else math.nan), box_mass(c), rotor


class _Box:
    """The parameters' ranges in logarithms, mapped to the unit cube."""

    def __init__(self, parameters=PARAMETERS):
        self.lo = np.log([p.low for p in parameters])
        self.hi = np.log([p.high for p in parameters])

    def values(self, z):
        return np.exp(self.lo + np.clip(z, 0.0, 1.0) * (self.hi - self.lo))

    def unit(self, values):
        return (np.log(values) - self.lo) / (self.hi - self.lo)


def sample(cfg, n, seed=1):
    """Latin-hypercube sample of the parameter box: rows (unit point, bending Hz, box mass kg, rotor modes Hz)."""
    box = _Box()
    rows = []
    for z in qmc.LatinHypercube(d=len(PARAMETERS), seed=seed).random(n):
        try:
            rows.append((z, *evaluate(cfg, box.values(z))))
        except StaticConvergenceError:
            continue
    return rows


def _objective(cfg, quantity):
    """f(z) on the unit cube to minimise: ``quantity(bending Hz, rotor modes Hz)`` plus a wall that pushes a tied
    box mass back into its range; 10 where the static solve fails or no bending is found."""
    box = _Box()

    def f(z):
        try:
            bend, mb, rotor = evaluate(cfg, box.values(z))
        except StaticConvergenceError:
            return 10.0
        value = quantity(bend, rotor)
        return (value if math.isfinite(value) else 10.0) + 10.0 * box_mass_wall(mb)
    return f


def bending_extreme(cfg, z0, sense, maxiter=40):
    """Lowest (sense = +1) or highest (sense = −1) axle horizontal bending from unit point ``z0``: L-BFGS-B on
    ±ln f. Returns (unit point, evaluate() there)."""
    f = _objective(cfg, lambda bend, rotor: sense * math.log(bend))
    res = minimize(f, z0, method='L-BFGS-B', bounds=[(0.0, 1.0)] * len(z0), options={'eps': 1e-3, 'maxiter': maxiter})
    return res.x, evaluate(cfg, _Box().values(res.x))


def least_gap_intrusion(cfg, z0, maxfev=1500):
    """The smallest :func:`gap_intrusion` from unit point ``z0`` (Powell: the intrusion jumps where a mode crosses
    a gap edge, so no gradients). Returns (unit point, intrusion, evaluate() there)."""
    f = _objective(cfg, lambda bend, rotor: gap_intrusion(rotor))
    res = minimize(f, z0, method='Powell', bounds=[(0.0, 1.0)] * len(z0),
                   options={'maxfev': maxfev, 'xtol': 1e-3, 'ftol': 1e-6})
    return res.x, res.fun, evaluate(cfg, _Box().values(res.x))


def worst_table1_error(z, cfg):
    """max_i |ln(f_i/f_Table1,i)| over the first five rotor modes at unit point ``z`` (5 where fewer than five
    or the static solve fails), plus the box-mass wall: what a fit of all five modes at equal weight must drive
    below ln 1.05 = 0.0488 to meet the issue."""
    try:
        c, model, op = apply(cfg, _Box().values(z))
    except StaticConvergenceError:
        return 5.0
    f = rotor_frequencies(model, op)
    if len(f) < 5:
        return 5.0
    return float(np.max(np.abs(np.log(f / TABLE1_HZ)))) + 10.0 * box_mass_wall(box_mass(c))


def global_fit(cfg, popsize=10, maxiter=30, seed=5, workers=2):
    """Differential evolution of :func:`worst_table1_error` over the whole box (no starting point, no weights).
    Returns (unit point, worst error, evaluations)."""
    res = differential_evolution(worst_table1_error, [(0.0, 1.0)] * len(PARAMETERS), args=(cfg,), popsize=popsize,
                                 maxiter=maxiter, seed=seed, workers=workers, updating='deferred', polish=False,
                                 tol=1e-4)
    return res.x, float(res.fun), int(res.nfev)


def _report_point(label, values, result, out):
    bend, mb, rotor = result
    print(f'{label}: axle horizontal bending {bend:.2f} Hz, box mass {mb:.1f} kg, first rotor modes '
          f'{np.round(rotor[:6], 2).tolist()} Hz', file=out)
    for p, v in zip(PARAMETERS, values):
        side = 'low end' if v <= p.low * 1.001 else 'high end' if v >= p.high * 0.999 else ''
        print(f'    {p.name:44s} {v:11.4g} {p.unit:12s} {side}', file=out)


def main(argv=None, out=sys.stdout):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--config', default=None, help='machine config (default: the default config)')
    ap.add_argument('--samples', type=int, default=256, help='Latin-hypercube points over the parameter box')
    ap.add_argument('--maxiter', type=int, default=40, help='L-BFGS-B iterations per bending extreme')
    ap.add_argument('--maxfev', type=int, default=1500, help='Powell evaluations for the least gap intrusion')
    ap.add_argument('--global-fit', type=int, default=0, metavar='GENERATIONS',
                    help='also fit all five modes at equal weight by differential evolution over the whole box, '
                         'this many generations of 190 points on 2 processes (30: about 12 min; default 0 = off)')
    args = ap.parse_args(argv)
    cfg = load_config(args.config or default_config_path())
    box = _Box()
    lo, hi = GAP_HZ
    print(f'Table 1 with {100 * TOLERANCE:.0f} % on each value leaves no room for a rotor mode in {lo:.2f} … '
          f'{hi:.2f} Hz', file=out)
    bend, _, rotor = evaluate(cfg, [p.get(cfg) for p in PARAMETERS])
    print(f'config: axle horizontal bending {bend:.2f} Hz; rotor modes in the gap '
          f'{[round(f, 2) for f in rotor if lo < f < hi]}', file=out)
    rows = [r for r in sample(cfg, args.samples) if box_mass_wall(r[2]) == 0.0]
    bends = np.array([r[1] for r in rows])
    intrusion = np.array([gap_intrusion(r[3]) for r in rows])
    print(f'sample: {len(rows)} of {args.samples} points with the tied box mass in {BOX_MASS_RANGE} kg; axle '
          f'bending {np.nanmin(bends):.2f} … {np.nanmax(bends):.2f} Hz; {np.count_nonzero(intrusion > 0)} of '
          f'{len(rows)} with a rotor mode in the gap', file=out)
    z_lo, low = bending_extreme(cfg, rows[int(np.nanargmin(bends))][0], +1, args.maxiter)
    _report_point('lowest bending', box.values(z_lo), low, out)
    z_hi, high = bending_extreme(cfg, rows[int(np.nanargmax(bends))][0], -1, args.maxiter)
    _report_point('highest bending', box.values(z_hi), high, out)
    z_gap, least, at_least = least_gap_intrusion(cfg, rows[int(np.argmin(intrusion))][0], args.maxfev)
    _report_point(f'least gap intrusion {least:.4f}', box.values(z_gap), at_least, out)
    if args.global_fit:
        z_fit, worst, nfev = global_fit(cfg, maxiter=args.global_fit)
        print(f'global fit ({nfev} evaluations): worst mode {100 * (math.exp(worst) - 1):.1f} % off (5 % needed); '
              f'Table 1 {np.round(TABLE1_HZ, 2).tolist()} Hz', file=out)
        _report_point('global fit', box.values(z_fit), evaluate(cfg, box.values(z_fit)), out)
    print(f'over the physical ranges the axle horizontal bending spans {low[0]:.2f} … {high[0]:.2f} Hz; the '
          f'least intrusion found is {least:.4f} (0 would leave the gap empty): '
          + ('Table 1 is out of reach of these ranges' if least > 0 else 'the gap can be emptied'), file=out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
