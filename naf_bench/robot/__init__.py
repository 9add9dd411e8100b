"""The robot: the UR10e arm written from its published parameters, the Shadow Hand on its flange, and arm IK."""
