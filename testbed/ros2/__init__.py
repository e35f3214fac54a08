"""The controllers as ROS 2 nodes (issue #25, docs/ros2.md): a world node running the testbed's loop,
one robot node per robot holding the scenario's tracker, a coordinator node for robots without a
world. Topic names and types: ``testbed.interop.topics``.

Nothing here imports rclpy at import time except the node modules (``world``, ``robot``,
``coordinator``, ``messages``), which the CLI imports only after
``testbed.ros2.environment.ensure_loadable()``; the rest of the testbed never needs ROS.
"""
