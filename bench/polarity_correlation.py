"""The sensor check's former ``polarity`` rule (e2ad42c), kept in the bench as the "before" of the
cross-spectral phase rule (``loco_vib.monitor.polarity``), not in the monitor.

The correlation of the vertical axes, 20–2000 Hz, of every pair of points, learnt over the
reference windows each with its motor speed and judged only within ±0.5 % of a reference window's
speed: a point all of whose strongly correlated pairs (|r| ≥ 0.3) turned sign (opposite sign, at
least half the reference's size) while most other pairs kept theirs was reported. The machine's
own vertical correlations turn sign along a speed ramp within 1.7 % of speed (a line sweeping
across a mode), hence the ±0.5 %: it missed every ramp and ``acceleration_run``.
"""
import math

import numpy as np

CORRELATION_BAND_HZ = (20.0, 2000.0)
MIN_R = 0.3                    # the former sensor_check.polarity_min_r
SPEED_TOLERANCE = 0.005        # the former sensor_check.polarity_speed_tolerance


def correlation_turned(now, ref):
    """Whether a pair's vertical correlation ``now`` has turned sign against its reference ``ref``
    (a strong pair, |ref| ≥ MIN_R, is the caller's to pick): opposite sign and at least half
    the reference's size."""
    return now * ref < 0 and abs(now) >= 0.5 * abs(ref)


class PolarityCheck:
    """Cross-point sign check of the vertical axes (the module docstring). Feed it the windows of
    all points that end at the same grid time; it learns the pair correlations over the first
    ``reference_windows`` such sets, each with its motor speed, then judges a window against the
    reference windows within ±SPEED_TOLERANCE of its speed (none: not judged) and returns
    {point: detail} for flipped points."""

    def __init__(self, settings, fs):
        from scipy import signal
        self.settings = settings
        self._sos = signal.butter(4, CORRELATION_BAND_HZ, 'bandpass', fs=fs, output='sos')
        self._reference = []        # [(motor rpm, {(p, q): r})], the learnt windows
        self._count = 0

    def _correlations(self, windows):
        from scipy import signal
        names = sorted(windows)
        x = np.array([signal.sosfiltfilt(self._sos, windows[p][2]) for p in names])
        c = np.corrcoef(x)
        return {(names[i], names[j]): float(c[i, j]) for i in range(len(names)) for j in range(i + 1, len(names))}

    def check(self, windows, rpm):
        """windows: point -> (3, n) window ending at the same time; rpm: motor speed. Returns
        {point: detail} (empty while learning, with fewer than 3 points, or without reference
        windows within ±SPEED_TOLERANCE of rpm)."""
        st = self.settings
        if len(windows) < 3 or not st.reference_windows or not (rpm and math.isfinite(rpm) and rpm > 0):
            return {}
        r = self._correlations(windows)
        if self._count < st.reference_windows:
            self._reference.append((float(rpm), r))
            self._count += 1
            return {}
        # the machine's own correlations turn sign within a speed bin (a line crossing a mode): the
        # reference holds only at the speeds it was learnt at
        refs = [d for s, d in self._reference if abs(s - rpm) <= SPEED_TOLERANCE * rpm]
        if not refs:
            return {}
        ref = {k: float(np.median([d[k] for d in refs if k in d])) for k in r if any(k in d for d in refs)}
        strong = {k: v for k, v in ref.items() if abs(v) >= MIN_R}
        turned = {k for k, v in strong.items() if correlation_turned(r[k], v)}
        out = {}
        for p in windows:
            mine = [k for k in strong if p in k]
            others = [k for k in strong if p not in k]
            if len(mine) >= 2 and all(k in turned for k in mine) and \
                    sum(k in turned for k in others) <= len(others) // 2:
                out[p] = (f'vertical correlation with {len(mine)} other points turned sign '
                          f'(e.g. {"-".join(mine[0])}: {r[mine[0]]:+.2f}, reference {ref[mine[0]]:+.2f})')
        return out
