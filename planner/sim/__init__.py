"""Closed-loop simulation: shared rollout types, the Python backend, the compiled kernel
(and the worker threads it keeps, ``threads.py``) and the plain oracle the backends are
tested against.

May import: core, spec, model, reference, control."""
