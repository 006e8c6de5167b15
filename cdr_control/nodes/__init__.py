"""ROS 2 nodes: thin wrappers over the algorithm classes (parameters, topics, timers)."""
