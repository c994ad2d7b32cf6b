"""Small truth bags written by hand, as the simulator lays them out: acceleration blocks stamped with their
first sample and logged at their end, a `loco_vib_simulator: faults` status once a second (stamped and logged
at the end of the block whose settings it reports), the onset of each active fault in it. The numbers a test
expects follow from the arguments here, not from a simulation."""
import numpy as np

from loco_vib.bag import BagWriter
from loco_vib.topics import cdr

ORIGIN_NS = 1_800_000_000_000_000_000
S = 1_000_000_000
FS_HZ = 1000.0
BLOCK = 50                                # samples: 0.05 s blocks


def _label(param):
    """The ground-truth label of a fault parameter: a sensor fault's own name, a mechanical one without 'fault.'."""
    return param if param.startswith('sensor.') else param.split('.', 1)[1]


def write_truth_bag(path, duration_s, faults=(), points=('bearing_left', 'bearing_right'), stamp_shift_ms=None,
                    statuses=(), origin_ns=ORIGIN_NS, live=False):
    """faults: [(parameter, value, onset_s, end_s or None)], each switched on at a block start. stamp_shift_ms:
    {point: (ms, from_s)}, that point's block stamps shifted from the block at from_s on (a time_offset fault's
    effect). statuses: extra [(data time s, [status dicts])] on /diagnostics (a pipeline's verdicts).
    origin_ns: the first sample's stamp. live: add the live node's realtime status beside each faults
    status (the end stamp of the last block printed to the µs, as the node does, and the block count)."""
    ORIGIN_NS = origin_ns      # noqa: N806 - the module's default, for this bag
    shift = dict(stamp_shift_ms or {})
    n_blocks = int(round(duration_s * FS_HZ / BLOCK))
    block_ns = int(BLOCK / FS_HZ * S)
    accel = np.zeros((BLOCK, 3))
    with BagWriter(path) as bag:
        for p in points:
            bag.add_topic(f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2')
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        msgs = []
        for b in range(n_blocks):
            start = ORIGIN_NS + b * block_ns
            for p in points:
                ms, from_s = shift.get(p, (0.0, 0.0))
                stamp = start + (int(ms * 1e6) if b * block_ns >= from_s * S else 0)
                msgs.append((start + block_ns, f'/loco_vib/accel/{p}', cdr.encode_accel_block(p, stamp, FS_HZ, accel)))
        for k in range(1, int(duration_s) + 1):      # a status at k s reports the block that ends there
            t_block = k - BLOCK / FS_HZ
            values, parts = {'fault.bearing_left.outer_race_depth_mm': '0', 'speed_rpm': '3200'}, []
            for param, value, onset, end in faults:
                on = onset <= t_block + 1e-9 and (end is None or t_block < end - 1e-9)
                values[param] = f'{value:g}' if on else ('1' if param.endswith('.gain') else '0')
                if on:
                    values[f'{_label(param)}.onset_s'] = f'{onset:g}'
                    parts.append(f'{_label(param)}={value:g}')
            st = {'level': 0, 'name': 'loco_vib_simulator: faults', 'hardware_id': '/loco_vib_simulator',
                  'message': 'active: ' + ', '.join(parts) if parts else 'no faults', 'values': values}
            sts = [st]
            if live:
                end = ORIGIN_NS + k * S
                sts.insert(0, {'level': 0, 'name': 'loco_vib_simulator: realtime', 'hardware_id': '/loco_vib_simulator',
                               'message': '', 'values': {'sim_time_s': f'{end / S:.6f}', 'block_size': str(BLOCK),
                                                         'blocks_published': str(int(k * FS_HZ / BLOCK)),
                                                         'sample_rate_hz': f'{FS_HZ:g}'}})
            msgs.append((ORIGIN_NS + k * S, '/diagnostics', cdr.encode_diagnostic_array(ORIGIN_NS + k * S, sts)))
        for t_s, sts in statuses:
            ns = ORIGIN_NS + int(round(t_s * S))
            msgs.append((ns, '/diagnostics', cdr.encode_diagnostic_array(ns, sts)))
        for log_ns, topic, raw in sorted(msgs, key=lambda m: m[0]):
            bag.write(topic, raw, log_ns, log_ns)
    return str(path)
