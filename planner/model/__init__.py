"""The robot model: URDF loading and checks, joint selection, the registry of robots
by name, the task space and inverse kinematics.

May import: planner.core, planner.spec."""
