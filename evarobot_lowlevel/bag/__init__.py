"""Bags: the topic contract, fast crash-safe writers, vectorised reading, analysis and recovery (no rclpy)."""

from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
from evarobot_lowlevel.bag.inputs import read_estimator_inputs
from evarobot_lowlevel.bag.reader import BagData, TopicData, read_bag
from evarobot_lowlevel.bag.recover import recover_bag
from evarobot_lowlevel.bag.writer import atomic_bag, write_series, write_sim_bag

__all__ = ['BagData', 'ChunkedBagWriter', 'TopicData', 'atomic_bag', 'contract_topics', 'read_bag',
           'read_estimator_inputs', 'recover_bag', 'write_series', 'write_sim_bag']
