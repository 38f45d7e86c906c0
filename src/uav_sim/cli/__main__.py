"""`python -m uav_sim.cli`."""

import sys

from uav_sim.cli.commands import main

sys.exit(main())
