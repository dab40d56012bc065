# Online estimate of the nutation decay from body rates, z = q + i r ~ exp((alpha + i Omega) t).
# t_hat is the time for the lateral rates to fall to 10 % of their value: ln(10) / |alpha|.
# Quantities that do not exist yet (no t_hat for a growing oscillation, no prediction
# received) are 0 and the matching flag is false: nothing here is ever NaN.
# A growing nutation (a minor-axis spinner, e.g. the stack before separation) is
# STATUS_GROWING with alpha > 0 its growth rate and alpha_std its standard deviation;
# the t_hat fields stay empty (has_t_hat false), and the time to grow tenfold is
# ln(10) / alpha, its 95 % interval ln(10) / (alpha +- 1.96 alpha_std).

uint8 STATUS_WAITING = 0          # too few samples to say anything
uint8 STATUS_CONVERGING = 1       # estimating; interval still wide
uint8 STATUS_CONVERGED = 2        # relative standard deviation of alpha below the threshold
uint8 STATUS_NO_NUTATION = 3      # lateral rates are at the noise level: nothing to fit
uint8 STATUS_GROWING = 4          # alpha > 0: the nutation grows, no damping time exists
uint8 STATUS_RESET = 5            # started over (dynamics reset or time jumped back)

std_msgs/Header header
string method                     # estimator, e.g. "ekf" or "matrix_pencil+nls"
uint8 status                      # STATUS_*

float64 alpha                     # decay rate, negative when damped [1/s]
float64 alpha_std                 # one standard deviation of alpha [1/s]
float64 nutation_frequency        # body-frame nutation frequency Omega [rad/s]
float64 nutation_frequency_std    # one standard deviation [rad/s]
float64 amplitude                 # |z| at header.stamp [rad/s]

bool has_t_hat                    # false when alpha >= 0 or nothing to fit
float64 t_hat                     # damping time to 10 % [s]
float64 t_hat_lower               # 95 % interval, lower end [s]
float64 t_hat_upper               # 95 % interval, upper end [s]; 0 when unbounded
bool t_hat_upper_bounded          # false when the alpha interval reaches 0

uint32 samples                    # samples used [1]
bool converged

# Gyro bias per lateral axis (imu input: a constant offset, plus its Gauss-Markov drift
# when the estimator models one), estimated along with the decay. Without has_bias
# (rates that are the truth, e.g. damper_state) all four are 0.
bool has_bias                     # the estimate includes the bias states
float64 bias_q                    # gyro bias on q [rad/s]
float64 bias_r                    # gyro bias on r [rad/s]
float64 bias_q_std                # one standard deviation of bias_q [rad/s]
float64 bias_r_std                # one standard deviation of bias_r [rad/s]

bool has_prediction               # a DecayPrediction was received
float64 t_hat_predicted           # analytic damping time [s]
float64 relative_error            # (t_hat - t_hat_predicted) / t_hat_predicted [1]
