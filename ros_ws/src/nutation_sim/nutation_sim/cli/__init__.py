"""The ``nutation-sim`` command line: one subcommand per offline job."""
