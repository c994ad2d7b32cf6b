"""The offline run into a rosbag2 MCAP bag, with the live simulator node's topics, types and QoS.

Topics (loco_vib.topics, absolute as the node publishes them with no namespace):
  /loco_vib/accel/<point>   sensor_msgs/msg/PointCloud2   one per block (fields t, ax, ay, az)
  /loco_vib/shaft_speeds    sensor_msgs/msg/JointState    one per block (angle, speed, torque)
  /clock                    rosgraph_msgs/msg/Clock       one per block (time of the block's end)
  /diagnostics              diagnostic_msgs/msg/DiagnosticArray  whenever the run loop hands statuses over
Log time of a block's messages = simulation time of the block's end, as a live recording would see them.
The run loop that produces the blocks is loco_vib.sim.run; `loco-vib simulate` and `loco-vib dataset`
call simulate_bag.
"""
from .. import topics
from ..bag import BagWriter
from ..bag.qos import qos_profile
from ..topics import cdr


def _offered(topic):
    return [qos_profile(topic.qos.reliability, topic.qos.durability, depth=topic.qos.depth)]


class SimulationBag:
    """Context manager: ``write_block`` / ``write_statuses`` as the sink of loco_vib.sim.run.run_offline."""

    def __init__(self, out_dir, points, shaft_names, sample_rate_hz):
        self.points, self.shaft_names, self.sample_rate_hz = list(points), list(shaft_names), sample_rate_hz
        self._bag = BagWriter(out_dir)

    def __enter__(self):
        self._bag.__enter__()
        self._accel = {p: '/' + topics.ACCEL.format(p) for p in self.points}
        self._speeds = '/' + topics.SHAFT_SPEEDS.name
        for name in self._accel.values():
            self._bag.add_topic(name, topics.ACCEL.msg_type, _offered(topics.ACCEL))
        self._bag.add_topic(self._speeds, topics.SHAFT_SPEEDS.msg_type, _offered(topics.SHAFT_SPEEDS))
        for t in (topics.CLOCK, topics.DIAGNOSTICS):
            self._bag.add_topic(t.name, t.msg_type, _offered(t))
        return self

    def __exit__(self, *exc):
        self.message_count = self._bag.message_count
        self.files = list(self._bag.files)
        return self._bag.__exit__(*exc)

    def write_block(self, stamp_ns, end_ns, blk):
        """One block's accelerations, shaft state (first sample) and the clock at its end (log time end_ns)."""
        fs = self.sample_rate_hz
        for p in self.points:
            if blk.published.get(p, True):   # dropout / lost block: nothing on that topic
                self._bag.write(self._accel[p], cdr.encode_accel_block(
                    p, stamp_ns + blk.stamp_offset_ns.get(p, 0), fs, blk.accel[p]), end_ns, end_ns)
        names = self.shaft_names
        self._bag.write(self._speeds, cdr.encode_joint_state(
            stamp_ns, names, [float(blk.shaft_angle_rad[n][0]) for n in names],
            [float(blk.shaft_speed_rad_s[n][0]) for n in names],
            [float(blk.shaft_torque_nm[n][0]) for n in names]), end_ns, end_ns)
        self._bag.write(topics.CLOCK.name, cdr.encode_clock(end_ns), end_ns, end_ns)

    def write_statuses(self, stamp_ns, statuses):
        """A DiagnosticArray of status dicts {level, name, hardware_id, message, values}."""
        self._bag.write(topics.DIAGNOSTICS.name, cdr.encode_diagnostic_array(stamp_ns, statuses), stamp_ns, stamp_ns)


def simulate_bag(config, out_dir, duration_s=None, *, changes=None, faults=(), scenario=None, seed=0,
                 sample_rate_hz=20000.0, block_size=1000, start_time_ns=0, progress=None, sim=None,
                 scenario_status=True):
    """One offline run written as a bag to ``out_dir``: what `loco-vib simulate` and `loco-vib dataset` run.

    Either ``scenario`` (a loco_vib.sim.scenario.Scenario; ``duration_s`` shortens or holds it) or the
    constant settings ``changes`` {setting name: value} from t = 0 s plus ``faults`` [(fault setting name,
    severity, onset_s)]. sim: an already built TransmissionSimulator of ``config`` at ``sample_rate_hz``
    (built here when None). scenario_status: write the '<node>: scenario' status (False for a scenario
    built from command-line options). Returns loco_vib.sim.run.run_offline's summary plus 'messages', 'files' and
    'settings' (the values in effect at the end). Raises SettingError naming the setting (out of range, or a
    fault on a component this machine lacks) before anything is written.
    """
    from .integrator import TransmissionSimulator
    from .run import check_fault_components, fault_schedule_scenario, run_offline
    if sim is None:
        sim = TransmissionSimulator(config, sample_rate_hz=sample_rate_hz, seed=seed)
    if scenario is None:
        check_fault_components(getattr(sim, 'model', None), [name for name, _value, _onset in faults])
        sim.settings.updated(**(changes or {}), **{name: value for name, value, _ in faults})
        scenario = fault_schedule_scenario(duration_s, dict(changes or {}), list(faults))
        scenario_status = False
    elif duration_s is not None:
        scenario = scenario.with_duration(duration_s)
    with SimulationBag(out_dir, sim.points, sim.shaft_names, sim.sample_rate_hz) as bag:
        summary = run_offline(sim, scenario, bag, block_size=block_size, seed=seed, start_time_ns=start_time_ns,
                              progress=progress, scenario_status=scenario_status)
    summary.update(messages=bag.message_count, files=bag.files, settings=dict(sim.settings.values))
    return summary
