"""`python -m uav_sim.cli`."""

import sys

from uav_sim.cli.entry import main

sys.exit(main())
