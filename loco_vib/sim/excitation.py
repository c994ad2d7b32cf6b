"""Known excitation inputs, sampled on the integrator's time grid (SI units).

- Random wheel-rail force: the paper's F = F0·rand N (rand uniform on [0, 1], §4.2), drawn at knots
  spaced 1/(2·bandwidth) and joined by a cubic spline, so the force is smooth and the equations
  stay well posed for a reference solver.
- Vertical track irregularity: the German high-speed spectra (low / high interference), as used in
  Chinese and European high-speed vehicle-track studies (e.g. Zhai 2020, Table 2.6):
      S_v(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²))   [m²/(rad/m)]
  with Ω_c = 0.8246 rad/m, Ω_r = 0.0206 rad/m, A_v = 2.119e-7 m·rad (low) / 1.080e-6 m·rad (high).
  A realisation is a sum of cosines with random phases over wavelengths 0.5–100 m (one per rail),
  evaluated exactly at nodes every TRACK_NODE_SPACING_M of track and by cubic Hermite interpolation
  (the exact slope at the nodes) in between (TrackIrregularity.profile).
"""
import math
from collections import OrderedDict

import numba
import numpy as np

GERMAN_TRACK = {
    'german_low': dict(A_v=2.119e-7, omega_c=0.8246, omega_r=0.0206),
    'german_high': dict(A_v=1.080e-6, omega_c=0.8246, omega_r=0.0206),
}


@numba.njit(cache=True, nogil=True)
def _catmull_rom(knots, k0, t, dt, out):
    """out[n, c] = the Catmull-Rom cubic through the knots (row j: knot k0 − 1 + j, spacing dt s) at t[n] (s):
    C1-continuous, through the knots. Compiled: the per-block NumPy version (four gathers and a dozen
    temporaries) cost a tenth of the integrator step. Returns the smallest knot index used."""
    kmin = 1 << 62
    for n in range(t.shape[0]):
        x = t[n] / dt
        k = int(math.floor(x))
        kmin = min(kmin, k)
        u = x - k
        i = k - k0 + 1
        for c in range(out.shape[1]):
            p0, p1, p2, p3 = knots[i - 1, c], knots[i, c], knots[i + 1, c], knots[i + 2, c]
            out[n, c] = 0.5 * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u ** 2
                               + (-p0 + 3 * p1 - 3 * p2 + p3) * u ** 3)
    return kmin


class RandomWheelForce:
    """Band-limited random force F0·rand(t) (N), reproducible from a seed, continuous across blocks."""

    def __init__(self, amplitude, bandwidth_hz, rng, count):
        self.amplitude = amplitude
        self.dt = 1.0 / (2.0 * bandwidth_hz)
        self.rng = rng
        self.count = count
        self._knots = rng.random((4, count))       # values at knot indices k0-1 .. k0+2
        self._k0 = 0                               # knot index of _knots[1]

    @property
    def last_knot(self):
        """Index of the last knot drawn so far (_knots row j holds knot k0 − 1 + j)."""
        return self._k0 - 2 + len(self._knots)

    def sample(self, t):
        """Forces (len(t), count) at increasing times t (s), t ≥ the previous call's times.

        Only the knots the next call can still need are kept, so memory stays bounded in a node
        that runs for days."""
        t = np.asarray(t, float)
        kmax = int(math.floor(t[-1] / self.dt)) + 2
        need = kmax - self.last_knot                  # knots drawn in index order: reproducible per seed
        if need > 0:
            self._knots = np.vstack([self._knots, self.rng.random((need, self.count))])
        val = np.empty((len(t), self.count))
        kmin = _catmull_rom(self._knots, self._k0, t, self.dt, val)
        # drop knots no longer needed
        drop = (kmin - 1) - self._k0 - 1
        if drop > 0:
            self._knots = self._knots[drop:]
            self._k0 += drop
        return self.amplitude * val


TRACK_NODE_SPACING_M = 0.01     # rail profile nodes: 50 per shortest wavelength (0.5 m)
TRACK_PANEL_NODES = 1024         # nodes per panel computed at once (10.24 m of track)
TRACK_PANELS_KEPT = 8            # panels cached per profile (the wheels are on one or two of them)


@numba.njit(cache=True, nogil=True)
def _cosine_panel(amp, omega, phase, s0, ds, z, dz):
    """z[r, j] = Σ_i amp_i cos(ω_i s_j + φ_ri) and dz = ∂z/∂s at s_j = s0 + j·ds (m), j < z.shape[1].

    Each cosine starts from its exact value at s0 and advances node by node by the rotation
    e^{iω_i·ds} (two multiply-adds instead of a cosine; the rotation's rounding over the ~10³ nodes
    of a panel stays near 1e-13 of the amplitude). No library sums a fixed set of incommensurate
    cosines on a grid (an FFT needs harmonics), hence this loop."""
    n = z.shape[1]
    for r in range(z.shape[0]):
        for j in range(n):
            z[r, j] = 0.0
            dz[r, j] = 0.0
        for i in range(amp.shape[0]):
            ph = omega[i] * s0 + phase[r, i]
            c, s = math.cos(ph), math.sin(ph)
            rc, rs = math.cos(omega[i] * ds), math.sin(omega[i] * ds)
            a, aw = amp[i], amp[i] * omega[i]
            for j in range(n):
                z[r, j] += a * c
                dz[r, j] -= aw * s
                c, s = c * rc - s * rs, s * rc + c * rs


@numba.njit(cache=True, nogil=True)
def _hermite(z, dz, j0, ds, s, out):
    """out[r, n] = the cubic Hermite interpolant of node values z[r, ·] and slopes dz[r, ·] (nodes j0, j0 + 1, …
    every ds m) at track positions s[n] (m). Its error on a cosine of wavenumber ω is below (ω·ds)⁴/384 of its
    amplitude: 7e-7 at the shortest wavelength (0.5 m) with ds = 1 cm, far less for the long waves that carry
    the profile's variance."""
    for n in range(s.shape[0]):
        x = s[n] / ds
        j = int(math.floor(x))
        u = x - j
        i = j - j0
        h00 = (1.0 + 2.0 * u) * (1.0 - u) * (1.0 - u)
        h10 = u * (1.0 - u) * (1.0 - u) * ds
        h01 = u * u * (3.0 - 2.0 * u)
        h11 = u * u * (u - 1.0) * ds
        for r in range(z.shape[0]):
            out[r, n] = h00 * z[r, i] + h10 * dz[r, i] + h01 * z[r, i + 1] + h11 * dz[r, i + 1]


class TrackIrregularity:
    """Vertical rail profile z(s) (m) along the track position s (m), one independent profile per rail.

    The profile is a fixed function of s (the realisation drawn from ``rng`` at construction): exact at the
    nodes s_j = j·TRACK_NODE_SPACING_M, computed a panel of TRACK_PANEL_NODES at a time from the panel's
    start (so a value never depends on which positions were asked for before) and kept for the next blocks;
    Hermite-interpolated between nodes (_hermite). Direct summation of the 400 cosines per rail at every
    point of the integrator's grid cost twice the integrator step; this costs about 1 % of it.
    """

    def __init__(self, level, rng, rails=2, components=400, wavelength_range=(0.5, 100.0)):
        self.level = level
        self.rails = rails
        if level == 'none':
            self.amp = None
            return
        p = GERMAN_TRACK[level]
        om = np.geomspace(2 * math.pi / wavelength_range[1], 2 * math.pi / wavelength_range[0], components + 1)
        d_om = np.diff(om)
        om_mid = 0.5 * (om[1:] + om[:-1])
        S = p['A_v'] * p['omega_c'] ** 2 / ((om_mid ** 2 + p['omega_r'] ** 2) * (om_mid ** 2 + p['omega_c'] ** 2))
        self.omega = om_mid
        self.amp = np.sqrt(2.0 * S * d_om)          # one-sided PSD → cosine amplitudes
        self.phase = rng.uniform(0, 2 * math.pi, size=(rails, components))
        self._panels = OrderedDict()                # panel index -> (z, dz), each (rails, TRACK_PANEL_NODES + 1)

    def _panel(self, p):
        """Node values and slopes (rails, TRACK_PANEL_NODES + 1) of panel p (nodes p·P … (p + 1)·P)."""
        panel = self._panels.get(p)
        if panel is None:
            shape = (self.rails, TRACK_PANEL_NODES + 1)
            panel = np.empty(shape), np.empty(shape)
            _cosine_panel(self.amp, self.omega, self.phase, p * TRACK_PANEL_NODES * TRACK_NODE_SPACING_M,
                          TRACK_NODE_SPACING_M, *panel)
            self._panels[p] = panel
            while len(self._panels) > TRACK_PANELS_KEPT:
                self._panels.popitem(last=False)
        else:
            self._panels.move_to_end(p)
        return panel

    def profile(self, s):
        """z (len(s), rails) in m at track positions s (m)."""
        s = np.ascontiguousarray(s, dtype=float)
        if self.amp is None:
            return np.zeros((len(s), self.rails))
        out = np.empty((self.rails, len(s)))
        if len(s) == 0:
            return out.T
        P, ds = TRACK_PANEL_NODES, TRACK_NODE_SPACING_M
        first, last = int(math.floor(s.min() / ds)) // P, (int(math.floor(s.max() / ds)) + 1) // P
        panels = [self._panel(p) for p in range(first, last + 1)]
        z = np.concatenate([panels[0][0]] + [pz[:, 1:] for pz, _ in panels[1:]], axis=1)
        dz = np.concatenate([panels[0][1]] + [pd[:, 1:] for _, pd in panels[1:]], axis=1)
        _hermite(z, dz, first * P, ds, s, out)
        return out.T

    def rms(self):
        return 0.0 if self.amp is None else float(np.sqrt(0.5 * np.sum(self.amp ** 2)))


class TrackTransition:
    """A change of track quality blended over ``length_m`` of track from position ``s0_m``.

    A new irregularity level is a new rail profile; switching at once would put a step of a few mm
    into the rail under the wheel (an impact no real track section has). The profile moves from the
    old to the new one with a raised-cosine weight along the track, so the rail stays smooth.
    """

    def __init__(self, old, new, s0_m, length_m):
        self.old, self.new, self.s0_m, self.length_m = old, new, float(s0_m), float(length_m)
        self.level = new.level
        self.amp = new.amp if old.amp is None and new.amp is None else True   # 'None' = no profile at all

    def done(self, s_m):
        """Whether the blend is over at track position ``s_m`` (then ``new`` alone describes the rail)."""
        return s_m >= self.s0_m + self.length_m

    def profile(self, s):
        """z (len(s), rails) in m at track positions s (m)."""
        s = np.asarray(s, float)
        u = np.clip((s - self.s0_m) / self.length_m, 0.0, 1.0)[:, None]
        w = 0.5 - 0.5 * np.cos(np.pi * u)
        return (1.0 - w) * self.old.profile(s) + w * self.new.profile(s)

    def rms(self):
        return self.new.rms()
