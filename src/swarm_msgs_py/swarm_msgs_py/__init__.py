"""Messages of the swarm infiltration graph, their DDS types, numpy converters and the node runtime.

The custom ``.msg`` files in ``msg/`` (ROS interface package ``swarm_msgs``) and the ROS 2 Jazzy standard
definitions shipped by ``rosbags`` are the single source of every message type: the DDS types
(:mod:`swarm_msgs_py.runtime`), the MCAP schemas (:mod:`swarm_msgs_py.definitions`) and the numpy
converters (:mod:`swarm_msgs_py.convert`) are all derived from them.
"""

__version__ = "0.1.0"
