"""The plan specification: the option table, defaults and TOML files.

May import: planner.core."""
