"""nutation-sim: a spinning spacecraft with a passive sliding mass-spring nutation damper.

The physics (``nutation_sim.core``), the decay estimators (``nutation_sim.estimation``)
and the bag layer (``nutation_sim.bag``) import without rclpy; the ROS 2 nodes in
``nutation_sim.nodes`` are thin shells around them.
"""

__version__ = "0.1.0"
