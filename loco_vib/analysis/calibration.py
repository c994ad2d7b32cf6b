"""Calibration of the assumed parameters to the paper's Table 1 (rad/s reading) and bearing resonance.

Table 1 of Yang et al. (2020) lists the first five natural frequencies at Ω = 374 rad/s as
ω = 314.1, 363.6, 540, 939, 1016 rad/s; the paper writes every ω in rad/s, so these are
49.99, 57.87, 85.94, 149.45, 161.70 Hz. The parameters the paper does not give (motor-shaft
journal, coupling, rotor inertia, gear blank, suspension, bearing contact stiffness, ...) are fitted,
each inside a stated physical range, so that the first five ``rotor``-family modes of
:func:`loco_vib.analysis.modal.modal_analysis` match, while the axle-box mass is tied to the
bearing-resonance calibration √(k̄_zz/m_b) = 7717 rad/s (paper §4.2) at every trial point.

The fit is a bounded least-squares problem in the logarithms of the parameters
(scipy.optimize.least_squares, 'trf'), residuals ln(f_i / f_Table1,i), from the pre-calibration
values. Run it with ``make calibrate`` (or ``python -m loco_vib.analysis.calibration``); it prints
the fitted values, their ranges and the resulting frequencies, and with ``--check`` fails when the
default config does not hold the fitted values.
"""
import argparse
import copy
import math
import sys
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..config import default_config_path, load_config
from ..model.assembly import build_model
from ..model.static import StaticConvergenceError, solve_static
from .modal import modal_analysis

TABLE1_RAD_S = np.array([314.1, 363.6, 540.0, 939.0, 1016.0])    # paper Table 1, ω in rad/s
TABLE1_HZ = TABLE1_RAD_S / (2 * math.pi)                          # 49.99, 57.87, 85.94, 149.45, 161.70 Hz
TABLE1_MOTOR_SPEED = 374.0                                        # rad/s, paper Table 1
BEARING_RESONANCE = 7717.0                                        # rad/s, ω_bn = √(k_yy/m_b), paper §4.2
AXLE_BOXES = ('bearing_left', 'bearing_right')
# Weights of ln(f_i/f_Table1,i). Mode 3 (85.94 Hz) is out of physical reach: the third rotor mode is the
# axle's horizontal bending, which stays above 97 Hz even when the fit is given that mode alone, and no
# point of the ranges found leaves Table 1's gap between modes 3 and 4 free of rotor modes (table1_gap,
# README), so it gets weight 0 and cannot drag the four reachable modes off; mode 2, which sits at the
# 5 % edge when all weigh alike, gets 2.
WEIGHTS = (1.0, 2.0, 0.0, 1.0, 1.0)
BOX_MASS_RANGE = (60.0, 150.0)                                    # kg, cast axle box (derived, not fitted)


@dataclass(frozen=True)
class Parameter:
    """One assumed config value: the components (or 'mesh', 'motor_shaft') and attribute it sets."""
    name: str
    targets: tuple                    # component names holding the value (all set alike)
    attribute: str                    # attribute name; 'support_stiffness[i]' indexes the list
    low: float
    high: float
    unit: str
    why: str                          # the physical range's source

    def get(self, cfg):
        return _get(cfg, self.targets[0], self.attribute)

    def set(self, cfg, value):
        for t in self.targets:
            _set(cfg, t, self.attribute, value)


def _holder(cfg, target):
    if target == 'motor_shaft_layout':
        return _MotorShaftLayout(cfg.shafts[0])
    if target == 'mesh':
        return cfg.meshes[0]
    if target.endswith('/inertia_ratio'):
        return _InertiaRatio(cfg.component(target.split('/')[0])[1])
    return cfg.component(target)[1]


def _get(cfg, target, attribute):
    if attribute.endswith(']'):
        name, idx = attribute[:-1].split('[')
        return float(getattr(_holder(cfg, target), name)[int(idx)])
    return float(getattr(_holder(cfg, target), attribute))


def _set(cfg, target, attribute, value):
    h = _holder(cfg, target)
    if attribute.endswith(']'):
        name, idx = attribute[:-1].split('[')
        vals = list(getattr(h, name))
        vals[int(idx)] = value
        setattr(h, name, vals)
    else:
        setattr(h, attribute, value)


class _InertiaRatio:
    """I_d/I_p of a rigid disc: set after I_p, so the fit cannot leave the physical 0.5 ≤ I_d/I_p (thin disc)."""

    def __init__(self, component):
        self.c = component

    @property
    def ratio(self):
        return self.c.diametral_inertia / self.c.polar_inertia

    @ratio.setter
    def ratio(self, value):
        self.c.diametral_inertia = value * self.c.polar_inertia


class _MotorShaftLayout:
    """The pinion shaft's layout: coupling hub at 0, motor-side bearing at ``overhang``, pinion 0.15 m and the
    gear-side bearing 0.27 m further, shaft end 0.03 m past it; one segment between components, so every
    component sits on an element boundary (the hand-set layout has overhang 0.15 m, journal 75 mm)."""
    OFFSETS = {'gearbox_bearing_motor_side': 0.0, 'pinion': 0.15, 'gearbox_bearing_gear_side': 0.27}

    def __init__(self, shaft):
        self.shaft = shaft

    @property
    def overhang(self):
        return next(c.position for c in self.shaft.components if c.name == 'gearbox_bearing_motor_side')

    @overhang.setter
    def overhang(self, value):
        self._layout(value, self.journal_diameter)

    @property
    def journal_diameter(self):
        return self.shaft.segments[0].outer_diameter

    @journal_diameter.setter
    def journal_diameter(self, value):
        self._layout(self.overhang, value)

    def _layout(self, overhang, diameter):
        from ..config.schema import Segment
        for c in self.shaft.components:
            if c.name in self.OFFSETS:
                c.position = overhang + self.OFFSETS[c.name]
        self.shaft.segments = [Segment(overhang, diameter, 0.0, max(2, round(overhang / 0.05))),
                               Segment(0.15, diameter, 0.0, 3), Segment(0.12, diameter, 0.0, 3),
                               Segment(0.03, diameter, 0.0, 1)]


PARAMETERS = (
    Parameter('motor rotor polar inertia', ('motor_rotor',), 'polar_inertia', 5.0, 10.0, 'kg·m²',
              '300–800 kW traction motor rotors'),
    Parameter('coupling hub mass', ('coupling_hub',), 'mass', 20.0, 80.0, 'kg',
              'gear-type coupling half (hub + sleeve) for 2–4 kN·m'),
    Parameter('coupling hub polar inertia', ('coupling_hub',), 'polar_inertia', 0.1, 0.8, 'kg·m²',
              'hub mass at r = 0.07–0.12 m'),
    Parameter('coupling hub diametral inertia', ('coupling_hub',), 'diametral_inertia', 0.05, 0.5, 'kg·m²',
              'about half the polar inertia, more for a long sleeve'),
    Parameter('motor shaft journal diameter', ('motor_shaft_layout',), 'journal_diameter', 0.065, 0.090, 'm',
              'pinion shaft: below the pinion root circle (74 mm) to its tip circle (101 mm)'),
    Parameter('motor shaft overhang', ('motor_shaft_layout',), 'overhang', 0.10, 0.25, 'm',
              'coupling hub to the motor-side gearbox bearing: hub width plus seal and bearing cover'),
    Parameter('gearbox bearing contact stiffness', ('gearbox_bearing_motor_side', 'gearbox_bearing_gear_side'),
              'contact_stiffness', 0.5e9, 3.0e9, 'N/m^(10/9)', 'Palmgren line contact, 16–25 mm rollers'),
    Parameter('axle-box contact stiffness', AXLE_BOXES, 'contact_stiffness', 1.5e9, 4.0e9, 'N/m^(10/9)',
              'Palmgren line contact, 34 mm rollers 45–60 mm long, inner + outer in series'),
    Parameter('axle-box inertia', AXLE_BOXES, 'housing_inertia', 1.0, 6.0, 'kg·m²', 'cast axle box 60–150 kg'),
    Parameter('primary suspension lateral stiffness', AXLE_BOXES, 'support_stiffness[0]', 2.0e6, 1.0e7, 'N/m',
              'CRH primary springs + rubber, per box'),
    Parameter('primary suspension longitudinal stiffness', AXLE_BOXES, 'support_stiffness[1]', 5.0e6, 3.0e7,
              'N/m', 'axle-box tie-rod / swing-arm node, per box'),
    Parameter('primary suspension vertical stiffness', AXLE_BOXES, 'support_stiffness[2]', 0.5e6, 2.0e6, 'N/m',
              'primary coil springs, per box'),
    Parameter('primary suspension rotational stiffness', AXLE_BOXES, 'support_rotational_stiffness', 1.0e6, 5.0e6,
              'N·m/rad', 'spring pair ±0.3–0.4 m about the box'),
    Parameter('big gear mass', ('big_gear',), 'mass', 80.0, 150.0, 'kg', 'z = 63, m = 6 mm gear wheel'),
    Parameter('big gear polar inertia', ('big_gear',), 'polar_inertia', 2.0, 5.0, 'kg·m²',
              'gear mass at r = 0.15–0.2 m (pitch radius 0.2 m)'),
    Parameter('big gear diametral / polar inertia', ('big_gear/inertia_ratio',), 'ratio', 0.5, 1.0, '',
              '0.5 for a thin disc or ring, more for a wide hub'),
    Parameter('big gear position', ('big_gear',), 'position', 0.50, 0.75, 'm',
              'inboard of the left wheel (0.30 m), gearbox width 0.2–0.45 m'),
    Parameter('mean mesh stiffness', ('mesh',), 'mean_stiffness', 1.5e9, 2.5e9, 'N/m',
              'ISO 6336 c_γ 15–25 N/(mm·µm) × 100 mm face width'),
    Parameter('wheel diametral inertia', ('wheel_left', 'wheel_right'), 'diametral_inertia', 9.4, 18.0, 'kg·m²',
              'I_o1/2 (thin disc) to a rim-heavy 305 kg wheel of 0.46 m radius'),
)


def box_resonance(model, op):
    """√(k̄_zz/m̄_b) in rad/s: mean vertical tangent stiffness and mass of the axle boxes."""
    boxes = [b for b in model.bearings if b.outer_dofs is not None]
    k = np.mean([op.bearing_stiffness[b.name][2, 2] for b in boxes])
    m = np.mean([model.M[b.outer_dofs[2], b.outer_dofs[2]] for b in boxes])
    return math.sqrt(k / m)


def tie_box_mass(cfg, start_kg=100.0, tol=1e-10, max_iter=30):
    """Set the axle-box mass so that √(k̄_zz/m_b) = 7717 rad/s (k̄_zz depends on the load, hence the loop).

    Starts from ``start_kg`` whatever the config holds and iterates to ``tol``, so the result (and the fit)
    does not depend on the config's own box mass. Returns (model, operating point) of the result."""
    mass = start_kg
    for _ in range(max_iter):
        for name in AXLE_BOXES:
            cfg.component(name)[1].housing_mass = mass
        model = build_model(cfg)
        op = solve_static(model)
        boxes = [b for b in model.bearings if b.outer_dofs is not None]
        new = np.mean([op.bearing_stiffness[b.name][2, 2] for b in boxes]) / BEARING_RESONANCE ** 2
        if abs(new / mass - 1) < tol:
            break
        mass = new
    for name in AXLE_BOXES:
        cfg.component(name)[1].housing_mass = new
    model = build_model(cfg)
    return model, solve_static(model)


def box_mass(cfg):
    """The axle-box mass (kg) of ``cfg`` (both boxes hold the same, tied by :func:`tie_box_mass`)."""
    return cfg.component(AXLE_BOXES[0])[1].housing_mass


def box_mass_wall(mass):
    """The derived box mass must stay in ``BOX_MASS_RANGE``: a soft wall, zero inside, the log distance outside."""
    lo, hi = BOX_MASS_RANGE
    return max(0.0, math.log(lo / mass)) + max(0.0, math.log(mass / hi))


def rotor_frequencies(model, op, count=5):
    """First ``count`` rotor-family damped natural frequencies (Hz) at Table 1's motor speed."""
    modes = modal_analysis(model, TABLE1_MOTOR_SPEED, count=count, operating_point=op, family='rotor')
    return np.array([m.frequency_hz for m in modes])


def apply(cfg, values, parameters=PARAMETERS):
    """A copy of ``cfg`` with the parameter values set and the box mass tied to the bearing resonance."""
    c = copy.deepcopy(cfg)
    for p, v in zip(parameters, values):
        p.set(c, float(v))
    model, op = tie_box_mass(c)
    return c, model, op


def _residuals(logv, cfg, parameters, weights):
    try:
        c, model, op = apply(cfg, np.exp(logv), parameters)
    except StaticConvergenceError:
        return np.full(6, 1.0)
    f = rotor_frequencies(model, op)
    r = weights[:len(f)] * np.log(f / TABLE1_HZ[:len(f)]) if len(f) else np.zeros(0)
    r = np.concatenate([r, np.full(5 - len(f), 1.0)])
    return np.append(r, 10.0 * box_mass_wall(box_mass(c)))


def fit(cfg, parameters=PARAMETERS, start=None, max_nfev=400, weights=None):
    """Least-squares fit; returns (values, config, model, operating point, scipy result)."""
    x0 = np.array([p.get(cfg) for p in parameters]) if start is None else np.asarray(start, float)
    lo = np.log([p.low for p in parameters])
    hi = np.log([p.high for p in parameters])
    x0 = np.clip(np.log(x0), lo + 1e-9, hi - 1e-9)
    res = least_squares(_residuals, x0, bounds=(lo, hi), args=(cfg, parameters, np.ones(5) if weights is None else np.asarray(weights, float)), diff_step=1e-3,
                        x_scale=hi - lo, max_nfev=max_nfev)
    values = np.exp(res.x)
    c, model, op = apply(cfg, values, parameters)
    return values, c, model, op, res


def report(values, cfg_fit, model, op, cfg_file=None, parameters=PARAMETERS, out=sys.stdout):
    """Print the fitted values with ranges, the resulting frequencies and (optionally) the config's values.

    Returns the largest relative difference between the fitted values and those in ``cfg_file``."""
    worst = 0.0
    print(f'{"parameter":44s} {"fitted":>11s} {"range":>24s}' + (f' {"config":>11s}' if cfg_file else ''), file=out)
    rows = list(zip(parameters, values))
    for p, v in rows:
        line = f'{p.name:44s} {v:11.4g} {p.low:11.4g} – {p.high:<10.4g} {p.unit}'
        if cfg_file is not None:
            cv = p.get(cfg_file)
            worst = max(worst, abs(cv / v - 1))
            line = f'{p.name:44s} {v:11.4g} {p.low:11.4g} – {p.high:<10.4g} {cv:11.4g} {p.unit}'
        print(line, file=out)
    mb = box_mass(cfg_fit)
    line = f'{"axle-box mass (tied: √(k̄_zz/m_b) = 7717 rad/s)":44s} {mb:11.4g} {BOX_MASS_RANGE[0]:11.4g} – ' \
           f'{BOX_MASS_RANGE[1]:<10.4g}'
    if cfg_file is not None:
        cv = box_mass(cfg_file)
        worst = max(worst, abs(cv / mb - 1))
        line += f' {cv:11.4g}'
    print(line + ' kg', file=out)
    f = rotor_frequencies(model, op)
    print(f'bearing resonance √(k̄_zz/m_b) = {box_resonance(model, op):.1f} rad/s (paper 7717)', file=out)
    print(f'{"mode":>4s} {"Table 1 (rad/s)":>16s} {"= Hz":>8s} {"model Hz":>9s} {"error":>7s}', file=out)
    for i, (t, fm) in enumerate(zip(TABLE1_HZ, f)):
        print(f'{i + 1:4d} {TABLE1_RAD_S[i]:16.1f} {t:8.2f} {fm:9.2f} {100 * (fm / t - 1):+6.1f} %', file=out)
    return worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--config', default=None, help='config holding the starting values (default: the default config)')
    ap.add_argument('--check', action='store_true',
                    help='exit 1 unless the config holds the fitted values (within 2 %%)')
    args = ap.parse_args(argv)
    path = args.config or default_config_path()
    cfg = load_config(path)
    start = [STARTING_VALUES.get(p.name, p.get(cfg)) for p in PARAMETERS]
    values, c, model, op, res = fit(cfg, start=start, weights=WEIGHTS)
    print(f'least squares: {res.nfev} evaluations, cost {res.cost:.3g} ({res.message})')
    worst = report(values, c, model, op, cfg_file=cfg)
    print(f'largest difference between the fit and {path}: {100 * worst:.2f} %')
    if args.check and worst > 0.02:
        print('the config does not hold the fitted values', file=sys.stderr)
        return 1
    return 0


# The values the fit starts from, so a rerun is independent of what the config already holds: the
# pre-calibration hand-set ("assumed") values, except six moved by hand towards the modes' sensitivities
# (a lighter rotor and a stiffer journal raise mode 1, a longer overhang with a heavier hub lowers the
# pinion-shaft pair, a stiffer longitudinal suspension raises modes 1-2), from which the local fit
# finds the better minimum.
STARTING_VALUES = {
    'motor rotor polar inertia': 6.0, 'coupling hub mass': 50.0, 'coupling hub polar inertia': 0.3,
    'coupling hub diametral inertia': 0.2, 'motor shaft journal diameter': 0.080, 'motor shaft overhang': 0.18,
    'gearbox bearing contact stiffness': 1.5e9, 'axle-box contact stiffness': 2.2e9, 'axle-box inertia': 2.0,
    'primary suspension lateral stiffness': 5.0e6, 'primary suspension longitudinal stiffness': 2.5e7,
    'primary suspension vertical stiffness': 1.0e6, 'primary suspension rotational stiffness': 2.0e6,
    'big gear mass': 110.0, 'big gear polar inertia': 3.2, 'big gear diametral / polar inertia': 0.53,
    'big gear position': 0.62, 'mean mesh stiffness': 2.0e9, 'wheel diametral inertia': 9.4,
}

if __name__ == '__main__':
    sys.exit(main())
