# Analytic prediction of the nutation decay from the linearised equations.
# model "paper": roots of the paper's quartic Delta(s); "coupled": eigenvalues of the
# coupled body-slider model linearised at steady spin.
# regime says whether the nutation decays (a major-axis spinner: t_hat) or grows (a
# minor-axis spinner such as the stack before separation, sigma < 1: t_grow); each
# time field keeps one meaning, and the one that does not apply is 0 with its flag false.

uint8 MODEL_PAPER = 0
uint8 MODEL_COUPLED = 1

uint8 REGIME_DECAY = 0            # nutation_alpha < 0: the nutation decays, t_hat given
uint8 REGIME_GROWTH = 1           # nutation_alpha > 0: it grows, t_grow given
uint8 REGIME_NOT_DRIVEN = 2       # rigid-body nutation frequency 0 (paper: sigma = 1): damper not driven
uint8 REGIME_NEUTRAL = 3          # nutation_alpha within round-off of 0
uint8 REGIME_NON_OSCILLATORY = 4  # no oscillatory nutation root (see roots_real, roots_imag)

std_msgs/Header header
uint8 model

float64[] roots_real              # real parts of the characteristic roots [1/s]
float64[] roots_imag              # imaginary parts [rad/s]
float64 nutation_alpha            # real part of the nutation root [1/s]
float64 nutation_frequency        # imaginary part of the nutation root, near |Omega| (> 0; in the body the nutation turns with the sign of Omega = p (sigma - 1)) [rad/s]

bool stable                       # every root has a negative real part
bool has_t_hat                    # false when the nutation root does not decay
float64 t_hat                     # exact damping time ln(10) / |alpha| [s]
float64 t_hat_approx              # from the paper's approximate F/2 [s]; 0 when F/2 <= 0
float64 initial_r                 # r0 used for y_max_approx [rad/s]; 0 when not given
float64 y_max_approx              # the paper's approximate slider amplitude [m]; 0 without r0
float64 omega_n_optimal           # slider natural frequency minimising t_hat [rad/s]
float64 spin_axis_offset          # predicted final spin-axis offset r0 / (p + Omega) [rad]

uint8 regime                      # REGIME_*
bool has_t_grow                   # true only for REGIME_GROWTH
float64 t_grow                    # time to grow tenfold ln(10) / nutation_alpha [s]; 0 unless has_t_grow
float64 doubling_time             # ln(2) / nutation_alpha [s]; 0 unless has_t_grow
float64 t_grow_approx             # ln(10) / (-F/2) from the paper's F/2 (< 0 when sigma < 1) [s]; 0 when F/2 >= 0

DamperParameters parameters       # what this was computed from
