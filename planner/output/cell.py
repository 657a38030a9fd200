"""What a plan in a work cell reports (#24): the segments of a sequence, the scene of the
JSON's inputs, and the reference as text (:class:`CellReport`, a base of
:class:`planner.output.result.PlanResult`)."""

from __future__ import annotations

from typing import Any

import numpy as np


class CellReport:
    """Methods of :class:`~planner.output.result.PlanResult` on sequences and scenes
    (it provides ``plan``, ``rollout``, ``shape`` and ``reference()``)."""

    def segments(self) -> list[dict[str, Any]]:
        """Each segment of a sequence (empty for one move): label, path, stop or
        pass-through, start, end and duration [s] of its motion, the dwell that follows
        it [s], its goal position [m, base frame], the
        end effector's distance from it at the segment's end [m], and for a stop when the
        end effector first came within the arrival position tolerance of it [s] (None:
        never)."""
        p = self.plan.problem
        if not p.waypoints:
            return []
        motion = self.reference().line
        ro, dt, robot = self.rollout, p.settings.dt, p.robot

        def position(k: int) -> np.ndarray:
            return robot.frame_pose(robot.q_from_dofs(ro.q[k])).translation

        out = []
        for i, w in enumerate(p.waypoints):
            begin, end = float(motion.starts[i]), float(motion.ends[i])
            goal = np.asarray(w.pose.translation, dtype=float)
            k = min(len(ro.t) - 1, int(round(end / dt)))
            near = None
            if w.stop:
                for j in range(int(round(begin / dt)), len(ro.t)):
                    if np.linalg.norm(position(j) - goal) <= p.arrival.position:
                        near = float(ro.t[j])
                        break
            out.append({
                "label": w.label, "path": w.path, "stop": w.stop,
                "start_s": begin, "end_s": end, "duration_s": end - begin,
                "dwell_s": float(w.dwell),
                "goal_position": goal.tolist(),
                "error_at_end_m": float(np.linalg.norm(position(k) - goal)),
                "reached_s": near,
            })
        return out

    def segment_lines(self) -> list[str]:
        """The summary's lines on the segments (none for one move): the total and each
        duration (and dwell), and when each stop was reached."""
        segments = self.segments()
        if not segments:
            return []
        total = sum(sg["duration_s"] + sg["dwell_s"] for sg in segments)
        parts = []
        for sg in segments:
            parts.append(f"{sg['duration_s']:.4f}")
            if sg["dwell_s"] > 0.0:
                parts.append(f"{sg['dwell_s']:.4f} dwell")
        lines = [f"segments: {len(segments)}, total {total:.4f} s = " + " + ".join(parts)]
        stops = [f"{sg['label']} {sg['reached_s']:.3f} s" for sg in segments
                 if sg["stop"] and sg["reached_s"] is not None]
        if stops:
            lines.append("stops reached (within the arrival position tolerance): "
                         + ", ".join(stops))
        return lines

    def sequence_timing(self) -> dict[str, Any]:
        """The JSON's ``inputs.timing`` of a sequence (``timing``: how each segment is
        timed, ``poly`` quintics or ``topp``)."""
        p = self.plan.problem
        if p.timing == "topp":
            profiles = p.segment_profiles
            return {"family": "sequence", "timing": "topp",
                    "parameters": {"segment_weights": list(self.shape[:-1]),
                                   "smoothing": self.shape[-1]},
                    "toppra_duration_s": [pr.duration for pr in profiles],
                    "segments": self.segments()}
        return {"family": "sequence", "timing": "poly",
                "parameters": {"segment_weights": list(self.shape)},
                "order": 5, "segments": self.segments()}

    def timing_parameters(self) -> str:
        """The timing law's scalar shape parameters as ``name value`` text (a sequence's
        weights are in its segment lines)."""
        return ", ".join(f"{k} {v:.4g}" for k, v in self.timing()["parameters"].items()
                         if not isinstance(v, list))

    def scene_inputs(self) -> dict[str, Any]:
        """``{"scene": ...}`` for the JSON's inputs: the obstacles, the clearance and the
        pairs checked; empty without a scene."""
        cm = self.plan.problem.collision
        if cm is None:
            return {}
        return {"scene": {**cm.scene.to_dict(), "clearance_m": cm.clearance,
                          "pairs": [list(cm.pair_names(k)) for k in range(len(cm.pairs))]}}

    def polynomials(self, digits: int = 4) -> list[str]:
        """The reference polynomials in powers of t (another timing law: each component
        as z0 + (zf - z0) s(t); a sequence: one line per segment)."""
        return self.reference().format(digits)
