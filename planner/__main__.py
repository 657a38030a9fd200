"""``python -m planner``: the ``plan`` command (planner.cli.plan)."""

import sys

from planner.cli.plan import main

if __name__ == "__main__":
    sys.exit(main())
