"""rclpy QoS profiles of the topic catalogue's offers (loco_vib.topics), for publishers and subscriptions."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def rclpy_qos(topic):
    """QoSProfile of a loco_vib.topics.Topic: its reliability and durability, KEEP_LAST(depth)."""
    q = topic.qos
    return QoSProfile(depth=q.depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy[q.reliability.upper()],
                      durability=DurabilityPolicy[q.durability.upper()])
