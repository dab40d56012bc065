"""Parameter files: reading and writing ROS 2 parameter YAML without rclpy
(:mod:`~nutation_sim.config.paramfile`) and the shipped ``config/*.yaml``
(:mod:`~nutation_sim.config.shipped`)."""
