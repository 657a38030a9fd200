"""The commands: ``plan`` and ``plan-compare``, their errors, progress bar and flags.

May import everything; nothing imports it but planner/__main__.py."""
