"""The suite as separate processes on one ROS graph: starting and stopping nodes
(:mod:`~nutation_sim.orchestration.processes`), the demo
(:mod:`~nutation_sim.orchestration.demo`) and the co-simulation run
(:mod:`~nutation_sim.orchestration.cosim`)."""
