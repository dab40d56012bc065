# The paper's spin-table test (Wadleigh, Galloway and Mathur, "Test Program"), SI units.
#
# From the paper: spin 3 cps (p = 6 pi = 18.8496 rad/s), m a^2 / I = 1.35e-2,
# omega_n / p ~ 1.1, lambda ~ 0.5 ("damped fundamental frequency ... approximately
# 3 cps with lambda ~ 0.5"), coning "damped in approximately 6 s".
#
# ASSUMED (not in the paper): inertia ratio sigma = Ix / Iy = 1.2. With it the
# paper's quartic gives t_hat = 4.2 s (10 % of the coning rate; ~4 % left at 6 s,
# which reads as "all damped" on a time exposure), and the inertial coning period
# 2 pi / (sigma p) = 0.28 s matches the paper's "about 1/3 sec" per circle. Iy,
# a and m are a plausible table (Iy = 0.4 kg m^2, a = 0.15 m) chosen so that
# mu = m a^2 / Iy = 1.35e-2 exactly; K and c then follow from omega_n / p = 1.1 and
# lambda = 0.5. The travel L = 25 mm is about twice the paper's y_max for r0 = 0.3 rad/s.
#
# Read by any node ("/**") and by `nutation-sim predict --params`.
/**:
  ros__parameters:
    model: paper
    mount: pivot
    spin_rate: 18.84955592153876      # p [rad/s] (3 cps)
    inertia:
      spin: 0.48                      # Ix [kg m^2]  (sigma = 1.2, assumed)
      transverse: 0.4                 # Iy [kg m^2]
    slider:
      mass: 0.24                      # m [kg]      (mu = m a^2 / Iy = 1.35e-2)
      offset: 0.15                    # a [m]
      stiffness: 103.1807922507486    # K [N/m]     (omega_n / p = 1.1)
      damping: 4.976282763286233      # c [N s/m]   (lambda = c / (2 sqrt(K m)) = 0.5)
      travel: 0.025                   # L [m], end stops at +-L
    initial:
      q: 0.0                          # [rad/s]
      r: 0.3                          # r0 [rad/s], the lateral rate after the impulse
      y: 0.0                          # [m]
      y_dot: 0.0                      # [m/s]
