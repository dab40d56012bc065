"""Host spacecraft simulations the damper can be co-simulated with (no rclpy here).

* :mod:`~nutation_sim.hosts.basilisk`: a Basilisk (``bsk``, AVS Lab) ``Spacecraft``
  hub stepped in lockstep with an external wrench (``basilisk.hub``), and the peer's
  monolithic reference, the hub plus Basilisk's own
  ``linearTranslationOneDOFStateEffector`` (``basilisk.reference``). Basilisk is an
  optional extra (``make setup BASILISK=1``); importing this package does not import
  it, the classes do when they are built.
"""
