"""The work cell: obstacles around the robot and the collision model of robot and cell.

- :mod:`planner.scene.obstacles`: the scene file (``[[obstacle]]`` entries: boxes,
  spheres, cylinders and meshes placed in the base frame), read and checked into a
  :class:`~planner.scene.obstacles.Scene`.
- :mod:`planner.scene.collision`: the robot's collision geometry (Pinocchio
  ``GeometryModel`` with coal) plus the obstacles, the pairs that are checked (adjacent
  links and SRDF ``<disable_collisions>`` skipped), and the clearance of a motion: the
  smallest distance along a simulated run, found by conservative advancement so that no
  tick below it is skipped.

Imports :mod:`planner.core`, :mod:`planner.spec` and :mod:`planner.model` only (layer
between the model and the reference).
"""
