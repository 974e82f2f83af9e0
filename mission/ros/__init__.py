"""The ROS 2 backend: the only package of the project that imports rclpy or ROS messages.

Importing ``mission.ros`` itself imports no ROS module; ``mission.ros.env`` sets the loopback
environment and must run before rclpy is imported. The adapter lives in ``mission.ros.adapter``.
"""
