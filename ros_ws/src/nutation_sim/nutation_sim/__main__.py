"""``python -m nutation_sim`` runs the command line."""

import sys

from nutation_sim.cli.main import main

sys.exit(main())
