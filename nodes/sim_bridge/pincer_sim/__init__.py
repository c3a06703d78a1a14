"""Pincer's simulated Baxter-style world (pybullet) and its ROS 2 bridge."""
