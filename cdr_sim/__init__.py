"""
cdr_sim: the simulated cross-domain robot, the paper's scenarios and the study tools.

``cdr_sim.dynamics`` and ``cdr_sim.disturbances`` import no rclpy.
"""
