"""The topics of loco_vib's streams: one catalogue of names, message types and offered QoS.

Used by the simulator, monitor, recorder and replay nodes, the offline bag of `loco-vib simulate`
and the bag readers (analyze, dataset windows, score). Relative names resolve in the node's
namespace (``/loco_vib/accel/<point>`` with none, ``/axle2/loco_vib/accel/<point>`` in ``/axle2``);
absolute ones are global. QoS as offered by the publishing node; the CDR of the messages is in
loco_vib.topics.cdr.
"""
import dataclasses
import re

POINT_CLOUD2 = 'sensor_msgs/msg/PointCloud2'
JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT32_MULTI_ARRAY = 'std_msgs/msg/Float32MultiArray'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
PARAMETER_EVENT = 'rcl_interfaces/msg/ParameterEvent'


@dataclasses.dataclass(frozen=True)
class Qos:
    """An offered QoS: reliability 'reliable'|'best_effort', durability 'volatile'|'transient_local',
    KEEP_LAST history of ``depth`` messages."""
    reliability: str
    durability: str
    depth: int


STREAM_QOS = Qos('best_effort', 'volatile', 5)        # the sensor-data profile (rclpy's qos_profile_sensor_data)
CLOCK_QOS = Qos('reliable', 'transient_local', 1)     # late joiners get the current time (as gazebo_ros)
DIAGNOSTICS_QOS = Qos('reliable', 'volatile', 10)


@dataclasses.dataclass(frozen=True)
class Topic:
    """One topic: ``name`` (``{point}`` for one topic per measurement point), ``msg_type``, ``qos``."""
    name: str
    msg_type: str
    qos: Qos

    def format(self, point=None):
        return self.name.format(point=point)


ACCEL = Topic('loco_vib/accel/{point}', POINT_CLOUD2, STREAM_QOS)          # simulator: one block per message
SHAFT_SPEEDS = Topic('loco_vib/shaft_speeds', JOINT_STATE, STREAM_QOS)    # simulator: angle, speed, torque
SPECTRUM = Topic('loco_vib/monitor/{point}/spectrum', FLOAT32_MULTI_ARRAY, Qos('reliable', 'volatile', 5))
ENVELOPE_SPECTRUM = Topic('loco_vib/monitor/{point}/envelope_spectrum', FLOAT32_MULTI_ARRAY,
                          Qos('reliable', 'volatile', 5))
DIAGNOSTICS = Topic('/diagnostics', DIAGNOSTIC_ARRAY, DIAGNOSTICS_QOS)    # simulator, monitor
CLOCK = Topic('/clock', CLOCK_TYPE, CLOCK_QOS)                            # simulator (publish_clock), replay
PARAMETER_EVENTS = Topic('/parameter_events', PARAMETER_EVENT, Qos('reliable', 'volatile', 1000))  # every node
CATALOGUE = (ACCEL, SHAFT_SPEEDS, SPECTRUM, ENVELOPE_SPECTRUM, DIAGNOSTICS, CLOCK, PARAMETER_EVENTS)

# How a bag reader recognises the simulator's streams whatever namespace they were recorded under.
ACCEL_MARK = ACCEL.name.split('{')[0]          # '.../loco_vib/accel/<point>'
SPEED_SUFFIX = SHAFT_SPEEDS.name               # '.../loco_vib/shaft_speeds'
_NS = r'(?:/[A-Za-z_][A-Za-z0-9_]*)*'
_SEGMENT = r'[A-Za-z_][A-Za-z0-9_]*'


def _pattern(topic):
    name = re.escape(topic.name).replace(re.escape('{point}'), _SEGMENT)
    return name if topic.name.startswith('/') else _NS + '/' + name


RECORD_PATTERNS = tuple((re.compile(_pattern(t)), t.msg_type) for t in CATALOGUE)


def is_catalogue_topic(name, msg_type):
    """True when ``name`` (absolute, any namespace for relative catalogue names) and ``msg_type`` are a
    catalogue topic: what the recorder records when no topic list is given."""
    return any(msg_type == t and pattern.fullmatch(name) for pattern, t in RECORD_PATTERNS)
