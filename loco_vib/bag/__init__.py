"""rosbag2 MCAP bags without ROS: writer and reader on the mcap library, schema text as rosbag2 writes
it, type hashes by rosbags, metadata.yaml v9, repair. Messages are serialized CDR bytes, never decoded
here (their CDR: loco_vib.topics.cdr); no rclpy import.
"""
from .metadata import BagError, BagWarning, TopicInfo
from .reader import Bag, open_bag
from .repair import repair_bag
from .writer import BagWriter

__all__ = ['Bag', 'BagError', 'BagWarning', 'BagWriter', 'TopicInfo', 'open_bag', 'repair_bag']
