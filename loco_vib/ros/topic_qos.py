"""rclpy QoS profiles of the topic catalogue's offers (loco_vib.topics), for publishers and subscriptions."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def rclpy_qos(topic, depth=None):
    """QoSProfile of a loco_vib.topics.Topic: its reliability and durability, KEEP_LAST(depth), the
    offer's depth unless ``depth`` is given (a subscription may queue more than its publisher)."""
    q = topic.qos
    return QoSProfile(depth=q.depth if depth is None else depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy[q.reliability.upper()],
                      durability=DurabilityPolicy[q.durability.upper()])
