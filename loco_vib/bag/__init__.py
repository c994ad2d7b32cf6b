"""rosbag2 MCAP bags without ROS: writer and reader on the mcap library, CDR and type hashes by
rosbags' typestore, schema text as rosbag2 writes it, metadata.yaml v9, repair.

No rclpy import anywhere in this package; messages are handled as serialized CDR bytes.
"""
from .metadata import BagError, BagWarning
from .reader import Bag, TopicInfo, open_bag
from .repair import repair_bag
from .writer import BagWriter

__all__ = ['Bag', 'BagError', 'BagWarning', 'BagWriter', 'TopicInfo', 'open_bag', 'repair_bag']
