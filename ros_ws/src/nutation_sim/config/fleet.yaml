# A fleet of three spin-table spacecraft of different dampers, SI units:
#
#   ros2 launch nutation_sim fleet.launch.py vehicles:=3 fleet:=<this file>
#
# The common part is the launch's params:= file (default spin_table.yaml). This file
# comes after it for every node of every vehicle, so its sections win, in the
# standard ROS forms: "/sc2/*:" reaches every node of sc2 (dynamics; with
# effector:=true the host and the damper; the estimator ignores these names), and
# "/sc2/dynamics:" one node. A vehicle without a section (sc4, sc5... with
# vehicles:=5) runs the common parameters.
#
# Predictions (nutation-sim predict --params spin_table.yaml plus these values):
#   sc1  the spin table itself, r0 = 0.3 rad/s              t_hat = 4.217 s
#   sc2  a thinner damping fluid, lambda = 0.30              t_hat = 5.390 s
#   sc3  a lighter slider (mu = 1.01e-2, omega_n/p = 1.1,    t_hat = 5.762 s
#        lambda = 0.5) on a body of sigma = 1.25
/sc1/*:
  ros__parameters:
    initial:
      r: 0.3                          # r0 [rad/s]
/sc2/*:
  ros__parameters:
    slider:
      damping: 3.0                    # c [N s/m]   (lambda = 0.30)
    initial:
      r: 0.2                          # r0 [rad/s]
/sc2/dynamics:
  ros__parameters:
    seed: 2                           # [1] the gyro noise of sc2's imu, its own
/sc3/*:
  ros__parameters:
    inertia:
      spin: 0.5                       # Ix [kg m^2] (sigma = 1.25)
    slider:
      mass: 0.18                      # m [kg]      (mu = 1.01e-2)
      stiffness: 77.4                 # K [N/m]     (omega_n / p = 1.10)
      damping: 3.73                   # c [N s/m]   (lambda = 0.50)
    initial:
      r: 0.25                         # r0 [rad/s]
