"""A rosbag2 MCAP bag with the live simulator node's topics and types, written block by block.

Topics (absolute, as the node publishes them with no namespace):
  /loco_vib/accel/<point>   sensor_msgs/msg/PointCloud2   one per block (fields t, ax, ay, az)
  /loco_vib/shaft_speeds    sensor_msgs/msg/JointState    one per block (angle, speed, torque)
  /clock                    rosgraph_msgs/msg/Clock       one per block (time of the block's end)
  /diagnostics              diagnostic_msgs/msg/DiagnosticArray  whenever the run loop hands statuses over
Log time of a block's messages = simulation time of the block's end, as a live recording would see them.
The run loop that produces the blocks is loco_vib.sim.run (this module only encodes and writes).
"""
from . import cdr
from .qos import qos_profile
from .writer import BagWriter

SENSOR_QOS = [qos_profile(reliability='best_effort', durability='volatile', depth=5)]
CLOCK_QOS = [qos_profile(reliability='reliable', durability='transient_local', depth=1)]
DIAGNOSTICS_QOS = [qos_profile(reliability='reliable', durability='volatile', depth=10)]


class SimulationBag:
    """Context manager: ``write_block`` / ``write_statuses`` as the sink of loco_vib.sim.run.run_offline."""

    def __init__(self, out_dir, points, shaft_names, sample_rate_hz):
        self.points, self.shaft_names, self.sample_rate_hz = list(points), list(shaft_names), sample_rate_hz
        self._bag = BagWriter(out_dir)

    def __enter__(self):
        self._bag.__enter__()
        for p in self.points:
            self._bag.add_topic(f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2', SENSOR_QOS)
        self._bag.add_topic('/loco_vib/shaft_speeds', 'sensor_msgs/msg/JointState', SENSOR_QOS)
        self._bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS)
        self._bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS_QOS)
        return self

    def __exit__(self, *exc):
        self.message_count = self._bag.message_count
        self.files = list(self._bag.files)
        return self._bag.__exit__(*exc)

    def write_block(self, stamp_ns, end_ns, blk):
        """One block's accelerations, shaft state (first sample) and the clock at its end (log time end_ns)."""
        fs = self.sample_rate_hz
        for p in self.points:
            self._bag.write(f'/loco_vib/accel/{p}', cdr.encode_accel_block(p, stamp_ns, fs, blk.accel[p]),
                            end_ns, end_ns)
        names = self.shaft_names
        self._bag.write('/loco_vib/shaft_speeds', cdr.encode_joint_state(
            stamp_ns, names, [float(blk.shaft_angle_rad[n][0]) for n in names],
            [float(blk.shaft_speed_rad_s[n][0]) for n in names],
            [float(blk.shaft_torque_nm[n][0]) for n in names]), end_ns, end_ns)
        self._bag.write('/clock', cdr.encode_clock(end_ns), end_ns, end_ns)

    def write_statuses(self, stamp_ns, statuses):
        """A DiagnosticArray of status dicts {level, name, hardware_id, message, values}."""
        self._bag.write('/diagnostics', cdr.encode_diagnostic_array(stamp_ns, statuses), stamp_ns, stamp_ns)
