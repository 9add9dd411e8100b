"""The Shadow Hand: its MJCF (from gymnasium-robotics), names, and the differentiable torch model.

Stage order: the hand sits beside ``objects`` at the start of the flow. It
imports nothing from ``sim``; ``sim`` (robot composition, lift test) and
``optim`` (grasp optimisation) use it. Importing the package loads neither
MuJoCo nor torch: ``constants`` and ``config`` are plain Python, ``mjcf`` needs
MuJoCo, ``model``/``energies`` need torch.

- constants: joint, link, actuator and fingertip names grouped by finger; HAND_ROOT_BODY
- mjcf: the package's hand MJCF as one string / MjSpec, wrist lock
- kinematics: pytorch-kinematics chain from a compiled MjModel (int-keyed joint types)
- geometry: visual meshes and collision primitives in link frames
- surface: the 500 query points and the self-penetration keypoints
- model: HandModel (31 parameters -> link poses, query points, keypoints)
- energies: E_pen, E_spen, E_pose
"""
