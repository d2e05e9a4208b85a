"""`python -m swarm_marl.cli`: the `swarm-marl` command."""

import sys

from swarm_marl.cli import main

sys.exit(main())
