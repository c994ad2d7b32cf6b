"""The evidence behind the sensor check's `gain` rules on a recorded bag (docs/sensor_check.md, "`gain`
told from a change of the machine"): per window set, each point's octave-band factor per axis against
its per-bin reference, and the transmissibility of the same set against the session's reference (per
axis and over all axes: the point's shift, the other pairs', the largest deviation of one of its pairs,
``transfer_check.point_shifts``), with the findings the monitor reported.

    python -m bench.bench_gain_evidence BAG [--gain POINT FACTOR ONSET_S] [--json FILE]

The bag runs through ``analyze_bag`` with the reference monitor's settings (``score --reference``: the
sensor reference over the first 4 windows). ``--gain`` multiplies one point's recorded samples by FACTOR
from ONSET_S (s after the first block): a sensitivity change in closed form. Prints the candidates (an
axis whose octave factor is beyond ±3 dB, or a point with a gain finding) and a summary of the
transmissibility quantities.
"""
import argparse
import json
import sys
from unittest import mock

import numpy as np


def _evidence(session, rows):
    """After the session judged a window set: one row per point and axis into ``rows``."""
    from loco_vib.monitor.sensor_check import common_band_factor
    from loco_vib.monitor.transfer_check import pair_shifts, point_shifts, transfer_spectra
    tg = session._transfer_gain
    if tg is None or tg.learning:
        return
    k = session._cross_point_k
    same = {p: m.last_window for p, m in session.monitors.items() if m.last_window and m.last_window[0] == k}
    usable = {p: w[1] for p, w in same.items() if session.monitors[p].sensor.last_levels is not None}
    if len(usable) < 3:
        return
    st = next(iter(session.monitors.values())).sensor.settings
    spectra = transfer_spectra(usable, next(iter(session.monitors.values())).fs, cells=tg._reference_cells)
    shifts = {axis: point_shifts(pair_shifts(spectra, tg._reference, st.cross_gain_min_coherence,
                                             st.cross_gain_min_cells, axis=axis))
              for axis in (None, 0, 1, 2)}
    for p in usable:
        chk, rpm = session.monitors[p].sensor, same[p][2]
        b = chk._speed_bin(rpm)
        ref = chk._reference_levels(b) if b is not None else None
        status = chk.status()
        for axis in range(3):
            row = {'k': int(k), 'point': p, 'axis': axis, 'rpm': float(rpm), 'faults': list(status.faults),
                   'gain': status.details.get('gain'), 'all_axes': shifts[None].get(p),
                   'this_axis': shifts[axis].get(p)}
            c = ref is not None and common_band_factor(chk.last_levels[2][axis], ref[2][axis], st.gain_band_min_share,
                                                       st.gain_min_bands)
            if c:
                row.update(factor_db=20.0 * np.log10(c[0]), spread_db=c[1], bands=c[2])
            rows.append(row)


def run(bag, gain=None):
    """The rows (``_evidence``) of ``bag``; gain (point, factor, onset s) or None."""
    from loco_vib.monitor import session as S
    from loco_vib.monitor.bag_analysis import analyze_bag
    from loco_vib.score.reference import reference_settings
    rows, first = [], {}
    checks, push = S.MonitorSession._cross_point_checks, S.MonitorSession.push

    def judged(self):
        before = self._cross_point_k
        checks(self)
        if self._cross_point_k != before:
            _evidence(self, rows)

    def scaled(self, point, stamp_ns, t_rel, accel):
        t0 = first.setdefault('stamp_ns', stamp_ns)
        if gain and point == gain[0] and (stamp_ns - t0) * 1e-9 >= gain[2]:
            accel = np.asarray(accel) * gain[1]
        return push(self, point, stamp_ns, t_rel, accel)
    with mock.patch.object(S.MonitorSession, '_cross_point_checks', judged), \
            mock.patch.object(S.MonitorSession, 'push', scaled):
        analyze_bag(bag, settings=reference_settings())
    return rows


def _text(v):
    return '-' if v is None else f'{v[0]:+.2f} dB (others {v[1]:.2f}, agree {v[2]:.2f}, {v[3]} pairs, dev {v[4]:.2f})'


def main(argv=None):
    p = argparse.ArgumentParser(prog='python -m bench.bench_gain_evidence', description=__doc__.splitlines()[0])
    p.add_argument('bag')
    p.add_argument('--gain', nargs=3, metavar=('POINT', 'FACTOR', 'ONSET_S'))
    p.add_argument('--json')
    a = p.parse_args(argv)
    gain = (a.gain[0], float(a.gain[1]), float(a.gain[2])) if a.gain else None
    rows = run(a.bag, gain)
    from loco_vib.monitor.sensor_check import SensorCheckSettings
    limit_db = 20 * np.log10(SensorCheckSettings().gain_ratio)
    for r in rows:
        if abs(r.get('factor_db', 0.0)) > limit_db or (r['gain'] and r['axis'] == 0):
            octaves = (f"{r['factor_db']:+.2f} dB (spread {r['spread_db']:.2f}, {r['bands']} bands)"
                       if 'factor_db' in r else '-')
            print(f"set {r['k']} {r['point']} axis {r['axis']} {r['rpm']:.0f} rpm: octaves {octaves}; "
                  f"transmissibility this axis {_text(r['this_axis'])}, all axes {_text(r['all_axes'])}; "
                  f"found: {r['gain'] or 'no gain'}")
    own = [abs(r['this_axis'][0]) for r in rows if r['this_axis'] and not r['faults']]
    dev = [r['all_axes'][4] / abs(r['all_axes'][0]) for r in rows if r['all_axes'] and 'gain' in r['faults']]
    print(f'{len({r["k"] for r in rows})} window sets; per-axis |shift| on points without a finding: largest '
          f'{max(own, default=float("nan")):.2f} dB; pair deviation / shift where gain was found: largest '
          f'{max(dev, default=float("nan")):.2f}')
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(rows, f, default=float)
    return 0


if __name__ == '__main__':
    sys.exit(main())
