"""`python -m swarm_marl.cli`: the `swarm-marl` command."""

import sys

from swarm_marl.cli import main

if __name__ == "__main__":  # not when a tool (e.g. the docs build) imports the module
    sys.exit(main())
