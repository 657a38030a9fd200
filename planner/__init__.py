"""Minimum motion time of end-effector trajectories under closed-loop control.

A URDF is loaded into Pinocchio, a polynomial task-space reference is tracked by a
J^T-PD controller with gravity compensation in simulation, and a genetic algorithm
(pymoo) searches the smallest motion time T_f whose *simulated* motion respects every
joint position, velocity and torque limit and arrives at the goal.
"""

__version__ = "0.1.0"
