"""Bags (rosbag2, MCAP) only: crash-safe writers, checksummed and vectorised reading, metadata, recovery (no rclpy)."""

from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
from evarobot_lowlevel.bag.reader import BagData, TopicData, read_bag
from evarobot_lowlevel.bag.recover import recover_bag
from evarobot_lowlevel.bag.writer import atomic_bag, write_series

__all__ = ['BagData', 'ChunkedBagWriter', 'TopicData', 'atomic_bag', 'contract_topics', 'read_bag',
           'recover_bag', 'write_series']
