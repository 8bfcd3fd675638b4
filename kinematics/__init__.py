"""Kinematics and rigid-body dynamics of the robot models (closed forms and plant-based)."""
