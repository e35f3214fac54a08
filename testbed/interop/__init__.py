"""Adapters between a run and the tools of the field: the ROS 2 topic contract shared by the ROS 2
nodes (``testbed.ros2``) and the log exports (MCAP, Rerun). Nothing here imports ROS or a viewer:
each exporter imports its own library lazily."""
