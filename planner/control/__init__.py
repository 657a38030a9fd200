"""Controller laws: the controller interface (``base``), the laws that implement it
(``jtpd``, ``osc``, ``joint``: jpd and ctc), the factory by name (``registry``, from
:data:`planner.spec.laws.LAWS`), shared numerics (``common``) and the automatic gains
(``gains``, ``osc_gains``, ``joint_gains``). Importing this package imports none of them.

May import: planner.core, planner.spec, planner.model, planner.reference."""
