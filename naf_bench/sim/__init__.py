"""Simulation: the MuJoCo world, its cameras, point clouds, and (later) the robot and lift test."""
