"""Campbell diagram: natural frequencies versus motor speed with mode tracking, and critical speeds.

The static operating point does not depend on the spin speed (gravity, axle load and torque set
it), so it is solved once and reused at every speed; only the gyroscopic term Ω·G and the
speed-dependent creep damping change. Modes are followed from one speed to the next by the modal
assurance criterion of the complex displacement shapes,
    MAC(a, b) = |aᴴb|² / (aᴴa · bᴴb),
with an optimal one-to-one assignment (scipy's linear_sum_assignment on 1 − MAC, plus a small
frequency-jump penalty to break ties between near-degenerate whirl pairs). A line whose best
match falls below ``min_mac`` is left as NaN at that speed (e.g. a mode that became overdamped)
and picked up again later against its last good shape.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..model.static import solve_static
from .modal import modal_analysis


def mac_matrix(shapes_a, shapes_b):
    """MAC between the columns of two complex shape matrices (n × p) and (n × q) → (p × q)."""
    A = np.asarray(shapes_a)
    B = np.asarray(shapes_b)
    cross = np.abs(A.conj().T @ B) ** 2
    na = np.real(np.einsum('ij,ij->j', A.conj(), A))
    nb = np.real(np.einsum('ij,ij->j', B.conj(), B))
    return cross / np.maximum(np.outer(na, nb), 1e-300)


@dataclass
class ExcitationLine:
    name: str                         # e.g. 'motor_shaft 1x', 'gear_mesh mesh'
    order: float                      # excitation frequency per motor revolution (Hz per Hz of motor speed)
    frequencies_hz: np.ndarray        # at each speed of the diagram


@dataclass
class Crossing:
    line: int                         # index of the tracked line
    excitation: str                   # ExcitationLine.name
    speed_rad_s: float                # critical motor speed (rad/s), linear interpolation
    frequency_hz: float

    @property
    def speed_rpm(self):
        return self.speed_rad_s * 60.0 / (2.0 * np.pi)


@dataclass
class TrackedLine:
    frequencies_hz: np.ndarray        # per speed, NaN where the mode was not found
    damping_ratios: np.ndarray
    kind: str                         # of the mode at the first speed
    whirl: list                       # per speed: forward | backward | none | ''
    family: str
    mac: np.ndarray                   # MAC with the previous matched shape, per speed (1 at the first)


@dataclass
class CampbellDiagram:
    speeds_rad_s: np.ndarray          # motor speed, rad/s
    lines: list                       # TrackedLine, ascending by frequency at the first speed
    excitations: list                 # ExcitationLine
    crossings: list = field(default_factory=list)

    def frequency_matrix(self):
        """(lines × speeds) natural frequencies in Hz."""
        return np.array([ln.frequencies_hz for ln in self.lines])


def excitation_orders(model):
    """[(name, order)]: 1× of every shaft (|speed ratio|) and the mesh order z_pinion·|ratio_pinion|."""
    out = [(f'{name} 1x', abs(sn.speed_ratio)) for name, sn in model.shafts.items() if sn.speed_ratio != 0]
    for m in model.meshes:
        ratio = abs(model.shafts[m.pinion_shaft].speed_ratio)
        out.append((f'{m.name} mesh', m.pinion_teeth * ratio))
    return out


def find_crossings(speeds, line_freqs, excitation_freqs):
    """Speeds where a line f(Ω) meets an excitation e(Ω): sign changes of f − e, linearly interpolated.

    Returns [(speed, frequency)]. Intervals with NaN are skipped; an exact touch at a grid point
    counts once.
    """
    d = np.asarray(line_freqs, float) - np.asarray(excitation_freqs, float)
    out = []
    for k in range(len(speeds) - 1):
        d0, d1 = d[k], d[k + 1]
        if not (np.isfinite(d0) and np.isfinite(d1)):
            continue
        if d0 == 0.0:
            out.append((float(speeds[k]), float(line_freqs[k])))
            continue
        if d0 * d1 < 0:
            t = d0 / (d0 - d1)
            s = speeds[k] + t * (speeds[k + 1] - speeds[k])
            f = line_freqs[k] + t * (line_freqs[k + 1] - line_freqs[k])
            out.append((float(s), float(f)))
    if len(d) and d[-1] == 0.0:
        out.append((float(speeds[-1]), float(line_freqs[-1])))
    return out


def campbell_diagram(model, speeds, count=10, operating_point=None, family=None, min_mac=0.3,
                     extra_candidates=10, frequency_weight=0.5):
    """Tracked natural frequencies (Hz) of the ``count`` lowest modes over motor speeds (rad/s).

    family: restrict to 'rotor' or 'suspension' modes (see modal.strain_energy_split), None = all.
    At each later speed ``count + extra_candidates`` modes are candidates for the assignment, so a
    tracked mode that moves past an untracked one is still found.
    """
    speeds = np.asarray(speeds, float)
    if speeds.ndim != 1 or len(speeds) < 1:
        raise ValueError('speeds: need at least one speed')
    op = operating_point if operating_point is not None else solve_static(model)
    first = modal_analysis(model, speeds[0], count=count, operating_point=op, family=family)
    nl, ns = len(first), len(speeds)
    freqs = np.full((nl, ns), np.nan)
    zetas = np.full((nl, ns), np.nan)
    macs = np.full((nl, ns), np.nan)
    whirls = [[''] * ns for _ in range(nl)]
    ref = np.array([m.shape for m in first]).T if nl else np.zeros((model.ndof, 0))
    ref_f = np.array([m.frequency_hz for m in first])
    for i, m in enumerate(first):
        freqs[i, 0], zetas[i, 0], macs[i, 0], whirls[i][0] = m.frequency_hz, m.damping_ratio, 1.0, m.whirl
    for s in range(1, ns):
        cand = modal_analysis(model, speeds[s], count=count + extra_candidates, operating_point=op, family=family)
        if not cand or not nl:
            continue
        shapes = np.array([m.shape for m in cand]).T
        cf = np.array([m.frequency_hz for m in cand])
        mac = mac_matrix(ref, shapes)
        jump = np.abs(ref_f[:, None] - cf[None, :]) / np.maximum(ref_f[:, None], 1e-9)
        cost = (1.0 - mac) + frequency_weight * np.minimum(jump, 1.0)
        rows, cols = linear_sum_assignment(cost)
        for i, j in zip(rows, cols):
            if mac[i, j] < min_mac:
                continue
            m = cand[j]
            freqs[i, s], zetas[i, s], macs[i, s], whirls[i][s] = m.frequency_hz, m.damping_ratio, mac[i, j], m.whirl
            ref[:, i] = shapes[:, j]
            ref_f[i] = cf[j]
    lines = [TrackedLine(freqs[i], zetas[i], first[i].kind, whirls[i], first[i].family, macs[i]) for i in range(nl)]
    excitations = [ExcitationLine(name, order, order * speeds / (2 * np.pi)) for name, order in excitation_orders(model)]
    crossings = []
    for i, ln in enumerate(lines):
        for ex in excitations:
            for sp, f in find_crossings(speeds, ln.frequencies_hz, ex.frequencies_hz):
                crossings.append(Crossing(i, ex.name, sp, f))
    crossings.sort(key=lambda c: (c.speed_rad_s, c.frequency_hz))
    return CampbellDiagram(speeds, lines, excitations, crossings)
