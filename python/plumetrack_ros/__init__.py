"""plumetrack's ground station: ROS 2 tools for the plumetrack graph (docs/ground_station.md).

- ``ros``: rclpy where ROS 2 is sourced, else ``compat``, the same API over Cyclone DDS with ROS 2
  naming (the bytes rclpy on rmw_cyclonedds_cpp sends).
- ``names``: the graph's topics, services and QoS presets, as the Rust side exports them.
- ``status``: the monitor behind ``plumetrack status``; ``cli``: the ``plumetrack`` command.
- ``mission``, ``topic``, ``params``, ``bag``: the mission, ``ros2 topic``/``param``-style tools and
  rosbag2 MCAP recording; ``dds`` and ``msgdefs``: the Cyclone DDS participant and the message
  classes built from the ``.msg``/``.srv`` files the Rust crates embed.
- ``testing``: loopback ports and node processes for the tests and benchmarks.
"""
