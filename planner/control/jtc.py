"""The effort-mode law of ros2_control's ``joint_trajectory_controller`` (``jtc``): per
joint a PID on the joint error plus a velocity feed-forward, and no model at all (no
gravity compensation, no inertia), written out in docs/modelling.md::

    tau_k = f (qd_d at t_k + dt) + Kp e_k + I_k + Kd (qd_d(t_k) - qd_k)
    I_0 = 0,   I_{k+1} = clamp(I_k + dt Ki e_k, -i_clamp, i_clamp)

with e_k = q_d(t_k) (-) q_k the joint error on the IK joint reference (as ``jpd``), f the
``ff_velocity_scale`` (default 0), dt the controller period. The integral term I [N·m]
is the law's state (:attr:`Controller.state_size` = nv): the torque of a tick uses the
term accumulated before it, then the term takes this tick's error (control_toolbox's
``Pid::compute_command``: command first, then the integral, then its clamp; the
anti-windup strategy "none", the joint trajectory controller's default). The
feed-forward velocity is the reference one period ahead, as the controller samples its
``command_next_`` at t + dt.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.control.joint import JointSpaceController
from planner.core.exceptions import ConfigError, option


class JointTrajectoryController(JointSpaceController):
    """PID per joint plus velocity feed-forward, no model (``jtc``, module docstring)."""

    law = "jtc"
    units = ("N·m/rad, N/m", "N·m·s/rad, N·s/m")
    feeds = ("q_d", "qd_d", "qd_ff")
    formula = ("tau = f qd_d(t + dt) + Kp (q_d - q) + I + Kd (qd_d - q_dot), "
               "I <- clamp(I + dt Ki (q_d - q), +-i_clamp) per tick")

    def __init__(self, robot, task, gains, problem=None):
        if gains.ki is None:
            raise ConfigError(f"{option('controller')} jtc needs its integral gain Ki, "
                              "integral clamp and feed-forward scale (Gains.with_integral)")
        super().__init__(robot, task, gains, problem)

    @property
    def state_size(self) -> int:  # type: ignore[override]
        """The integral term I per joint [N·m or N]."""
        return self.robot.nv

    def feed(self, reference, dt: float, n: int) -> dict[str, np.ndarray]:
        """jpd's ``q_d``, ``qd_d`` and ``qd_ff`` (n, nv): qd_d one period ahead."""
        ahead = super().feed(reference, dt, n + 1)
        return {"q_d": ahead["q_d"][:n], "qd_d": ahead["qd_d"][:n],
                "qd_ff": ahead["qd_d"][1:]}

    def batch_torque(self, Q, V, P_d, R_d, error=None, feed=None, state=None,
                     next_state=None, dt=0.0):
        self.task_error(Q, P_d, R_d, error)
        g = self.gains
        e = self.joint_error(Q, feed["q_d"])
        pid = (g.kp * e + state) + g.kd * (feed["qd_d"] - V)
        tau = g.ff_velocity * feed["qd_ff"] + pid
        if next_state is not None:
            np.clip(state + (dt * g.ki) * e, -g.i_clamp, g.i_clamp, out=next_state)
        return tau

    def kernel_parameters(self) -> dict:
        g = self.gains
        return {"kp": g.kp, "kd": g.kd, "null_damping": 0.0, "ki": g.ki,
                "i_clamp": g.i_clamp, "ff_velocity": g.ff_velocity}

    def oracle_torque(self, model, data, q, v, p_d, R_d, feed, state=None):
        """Kp e + Kd (qd_d - v) + I + f qd_ff, no model term."""
        g = self.gains
        e = pin.difference(model, q, feed["q_d"])
        return g.kp * e + g.kd * (feed["qd_d"] - v) + state + g.ff_velocity * feed["qd_ff"]

    def oracle_next_state(self, model, data, q, v, feed, state, dt):
        """I + Ki e dt, then clamped to [-i_clamp, i_clamp]."""
        g = self.gains
        e = pin.difference(model, q, feed["q_d"])
        return np.minimum(np.maximum(state + g.ki * e * dt, -g.i_clamp), g.i_clamp)
