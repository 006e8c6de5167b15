"""
cdr_control: guidance and control for small cross-domain (ground / water) robots.

The algorithm modules (``cdr_control.guidance``, ``cdr_control.control``,
``cdr_control.geometry``, ``cdr_control.terrain``, ``cdr_control.mixing``) import no rclpy
and can be used from a notebook. ``cdr_control.nodes`` holds the thin ROS 2 wrappers.
"""

__version__ = '0.1.0'
