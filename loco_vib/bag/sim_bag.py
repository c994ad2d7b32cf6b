"""Write a simulation run as a rosbag2 MCAP bag with the live simulator node's topics and types.

Topics (absolute, as the node publishes them with no namespace):
  /loco_vib/accel/<point>   sensor_msgs/msg/PointCloud2   one per block (fields t, ax, ay, az)
  /loco_vib/shaft_speeds    sensor_msgs/msg/JointState    one per block (angle, speed, torque)
  /clock                    rosgraph_msgs/msg/Clock       one per block (time of the block's end)
  /diagnostics              diagnostic_msgs/msg/DiagnosticArray  1 Hz of simulation time (faults = ground truth)
Log time of a block's messages = simulation time of the block's end, as a live recording would see them.
"""
import time

from ..sim.sensors import SensorChain
from ..sim.settings import ground_truth
from . import cdr
from .qos import qos_profile
from .writer import BagWriter

SENSOR_QOS = [qos_profile(reliability='best_effort', durability='volatile', depth=5)]
CLOCK_QOS = [qos_profile(reliability='reliable', durability='transient_local', depth=1)]
DIAGNOSTICS_QOS = [qos_profile(reliability='reliable', durability='volatile', depth=10)]
NODE_NAME = 'loco_vib_simulator'


def _level_values(values):
    return {k: (f'{v:.9g}' if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v))
            for k, v in values.items()}


def write_simulation_bag(sim, out_dir, duration_s, *, block_size=1000, start_time_ns=0, schedule=(),
                         progress=None, diagnostics_period_s=1.0, seed=0):
    """Run ``sim`` for ``duration_s`` and write the bag; returns a summary dict.

    Every block goes through the simulator's sensor chain (seeded with ``seed``), as in the node.
    schedule: list of (time_s, SimulationSettings) applied at the first block starting at or after time_s.
    progress: callable(done_s, total_s, wall_s) or None.
    """
    fs = sim.sample_rate_hz
    n_blocks = int(round(duration_s * fs / block_size))
    pending = sorted(schedule, key=lambda x: x[0])
    sensors = SensorChain.for_simulator(sim, seed)
    wall0 = time.perf_counter()
    with BagWriter(out_dir) as bag:
        for p in sim.points:
            bag.add_topic(f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2', SENSOR_QOS)
        bag.add_topic('/loco_vib/shaft_speeds', 'sensor_msgs/msg/JointState', SENSOR_QOS)
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS)
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS_QOS)
        next_diag = 0.0
        for k in range(n_blocks):
            t_block = k * block_size / fs
            while pending and pending[0][0] <= t_block + 1e-12:
                sim.apply_settings(pending.pop(0)[1])
            blk = sensors.measure(sim.step_block(block_size), sim.settings)
            stamp = start_time_ns + (k * block_size * 10 ** 9) // int(fs) if float(fs).is_integer() \
                else start_time_ns + int(round(k * block_size / fs * 1e9))
            end = start_time_ns + ((k + 1) * block_size * 10 ** 9) // int(fs) if float(fs).is_integer() \
                else start_time_ns + int(round((k + 1) * block_size / fs * 1e9))
            for p in sim.points:
                if blk.published.get(p, True):   # dropout / lost block: nothing on that topic
                    bag.write(f'/loco_vib/accel/{p}', cdr.encode_accel_block(
                        p, stamp + blk.stamp_offset_ns.get(p, 0), fs, blk.accel[p]), end, end)
            names = sim.shaft_names
            bag.write('/loco_vib/shaft_speeds', cdr.encode_joint_state(
                stamp, names, [float(blk.shaft_angle_rad[n][0]) for n in names],
                [float(blk.shaft_speed_rad_s[n][0]) for n in names],
                [float(blk.shaft_torque_nm[n][0]) for n in names]), end, end)
            bag.write('/clock', cdr.encode_clock(end), end, end)
            t_end = (k + 1) * block_size / fs
            if t_end >= next_diag - 1e-12:
                next_diag += diagnostics_period_s
                message, values = ground_truth(sim.settings, blk)
                wall = time.perf_counter() - wall0
                statuses = [
                    {'level': 0, 'name': f'{NODE_NAME}: realtime', 'hardware_id': f'/{NODE_NAME}',
                     'message': 'offline run (loco-vib simulate), as fast as possible',
                     'values': _level_values({'target_real_time_factor': 0.0,
                                              'achieved_real_time_factor': t_end / max(wall, 1e-9),
                                              'sample_rate_hz': fs, 'block_size': block_size})},
                    {'level': 0, 'name': f'{NODE_NAME}: faults', 'hardware_id': f'/{NODE_NAME}',
                     'message': message, 'values': _level_values(values)}]
                bag.write('/diagnostics', cdr.encode_diagnostic_array(end, statuses), end, end)
            if progress is not None:
                progress(t_end, n_blocks * block_size / fs, time.perf_counter() - wall0)
        count = bag.message_count
        files = list(bag.files)
    wall = time.perf_counter() - wall0
    return {'duration_s': n_blocks * block_size / fs, 'messages': count, 'files': files, 'wall_s': wall,
            'real_time_factor': n_blocks * block_size / fs / max(wall, 1e-9)}
