# Analytic prediction of the nutation decay from the linearised equations.
# model "paper": roots of the paper's quartic Delta(s); "coupled": eigenvalues of the
# coupled body-slider model linearised at steady spin.

uint8 MODEL_PAPER = 0
uint8 MODEL_COUPLED = 1

std_msgs/Header header
uint8 model

float64[] roots_real              # real parts of the characteristic roots [1/s]
float64[] roots_imag              # imaginary parts [rad/s]
float64 nutation_alpha            # real part of the nutation root [1/s]
float64 nutation_frequency        # imaginary part of the nutation root, near Omega [rad/s]

bool stable                       # every root has a negative real part
bool has_t_hat                    # false when the nutation root does not decay
float64 t_hat                     # exact damping time ln(10) / |alpha| [s]
float64 t_hat_approx              # from the paper's approximate F/2 [s]
float64 initial_r                 # r0 used for y_max_approx [rad/s]; 0 when not given
float64 y_max_approx              # the paper's approximate slider amplitude [m]; 0 without r0
float64 omega_n_optimal           # slider natural frequency minimising t_hat [rad/s]
float64 spin_axis_offset          # predicted final spin-axis offset r0 / (p + Omega) [rad]

DamperParameters parameters       # what this was computed from
