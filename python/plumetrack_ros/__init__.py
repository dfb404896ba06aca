"""plumetrack's Python ROS 2 tools (ground station, interop tests).

Speaks Eclipse Cyclone DDS with ROS 2 naming (``rt/`` topics, ``pkg::msg::dds_::Name_``
types, XCDR1): the bytes rclpy sends. (rclpy itself cannot be installed here.)
Message classes are built from the ``.msg``/``.srv`` files in ``interfaces/ros``, the
same definitions the Rust crates embed.
"""
