# The design case of the paper's Fig. 4: m a^2 / Iy = 6.46e-4, p = 11.3 rad/s, SI units.
#
# The paper gives only mu and p for Figs. 3-5 (t_hat against omega_n / p).
# ASSUMED: inertia ratio sigma = Ix / Iy = 1.2 and damping ratio lambda = 0.5 (the
# test damper's value); omega_n / p = 1.1 here (sweep it to redraw the figure).
# The scale (Iy = 100 kg m^2, a = 0.5 m, so m = mu Iy / a^2 = 0.2584 kg) is a
# plausible small spacecraft; the groups, and so t_hat, do not depend on it.
/**:
  ros__parameters:
    model: paper
    mount: pivot
    spin_rate: 11.3                   # p [rad/s]
    inertia:
      spin: 120.0                     # Ix [kg m^2]  (sigma = 1.2, assumed)
      transverse: 100.0               # Iy [kg m^2]
    slider:
      mass: 0.2584                    # m [kg]      (mu = 6.46e-4)
      offset: 0.5                     # a [m]
      stiffness: 39.92406616          # K [N/m] (omega_n / p = 1.1)
      damping: 3.211912               # c [N s/m] (lambda = 0.5, assumed)
      travel: 0.05                    # L [m], end stops at +-L
    initial:
      q: 0.0                          # [rad/s]
      r: 0.05                         # r0 [rad/s]
      y: 0.0                          # [m]
      y_dot: 0.0                      # [m/s]
