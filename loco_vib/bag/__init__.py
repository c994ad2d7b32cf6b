"""rosbag2-compatible MCAP bags without ROS: CDR codecs, schema text, writer, reader, repair.

No rclpy import anywhere in this package; messages are handled as serialized CDR bytes.
"""
from .metadata import BagError, BagWarning
from .reader import Bag, TopicInfo, open_bag
from .repair import repair_bag
from .writer import BagWriter

__all__ = ['Bag', 'BagError', 'BagWarning', 'BagWriter', 'TopicInfo', 'open_bag', 'repair_bag']
