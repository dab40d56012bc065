# The spin-table satellite (config/spin_table.yaml) on its upper stage, from the end of
# spin-up to separation: the paper's second requirement ("the damper must not
# appreciably disturb the motion of the parent or launch vehicle prior to separation").
# SI units. Read by `nutation-sim predict --stack FILE`.
#
# ASSUMED (a plausible small spin-stabilised solid kick stage; nothing here is from the
# paper):
#   stage   30 kg at burnout (propellant left out: the stack phase is taken at the
#           coast's inertias), a uniform cylinder of radius 0.2 m and length 0.8 m:
#           Ix = m R^2 / 2 = 0.6, Iy = m (3 R^2 + L^2) / 12 = 1.9 kg m^2 about its own
#           centre of mass.
#   satellite  20 kg, 0.3 m tall, its centre of mass 0.55 m above the stage's;
#           Ix = 0.48, Iy = 0.4 kg m^2 (spin_table.yaml), the slider 0.15 m above the
#           satellite's centre of mass.
#   stack   centre of mass 20 * 0.55 / 50 = 0.22 m above the stage's, so
#           Ix = 0.6 + 0.48 = 1.08 kg m^2,
#           Iy = 1.9 + 30 * 0.22^2 + 0.4 + 20 * 0.33^2 = 5.93 kg m^2 (sigma = 0.182),
#           damper arm a = 0.33 + 0.15 = 0.48 m, mass without the slider 49.76 kg.
#   spin    the satellite's 3 cps (spin_rate left out: taken from the satellite file).
#   timeline  150 s from the end of spin-up to separation; spin-up leaves a lateral
#           rate of 0.01 rad/s (a nutation angle of 0.17 deg).
stack:
  satellite: spin_table.yaml      # the satellite's parameter file: slider m, K, c, travel
  model: coupled                  # coupled | paper
  mount: free                     # the stack floats free in flight
  mass: 49.76                     # M, stack mass without the slider [kg]
  inertia:
    spin: 1.08                    # Ix about the stack's centre of mass [kg m^2]
    transverse: 5.93              # Iy [kg m^2]
  slider_offset: 0.48             # a, stack centre of mass to the slider's neutral point [m]
  separation_time: 150.0          # end of spin-up to separation [s]
  lateral_rate: 0.01              # r(0), lateral body rate left by spin-up [rad/s]
