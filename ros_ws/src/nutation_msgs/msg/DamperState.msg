# State of the spinning body and its nutation damper at header.stamp.
# Body axes: x is the spin axis, the slider moves along y; SI units (REP 103).
# Every float is finite: a state that cannot be integrated is held at its last
# finite value and flagged in status, never published as NaN.

# model
uint8 MODEL_PAPER = 0     # the paper's four equations as published
uint8 MODEL_COUPLED = 1   # body plus point mass on a rail, nothing neglected

# contact: which end stop the slider touches
uint8 CONTACT_NONE = 0
uint8 CONTACT_LOWER = 1   # at y = -slider_travel
uint8 CONTACT_UPPER = 2   # at y = +slider_travel

# status: a bit field
uint8 STATUS_OK = 0
uint8 STATUS_END_STOP = 1         # the slider hit an end stop since the last message
uint8 STATUS_PINNED = 2           # the slider rests against an end stop (omega_n < p runs it out)
uint8 STATUS_DIVERGED = 4         # the integration failed; state held at the last finite value
uint8 STATUS_INPUT_REJECTED = 8   # a non-finite or out-of-range input was rejected since the last message
uint8 STATUS_TORQUE_ACTIVE = 16   # an external torque is being applied

std_msgs/Header header            # stamp: simulation time; frame_id: the body frame
uint8 model

float64 p                         # body rate about x (spin) [rad/s]
float64 q                         # body rate about y [rad/s]
float64 r                         # body rate about z [rad/s]
float64 y                         # slider displacement along body y [m]
float64 y_dot                     # slider velocity along body y [m/s]

geometry_msgs/Quaternion orientation  # attitude, body frame to inertial frame [1]
geometry_msgs/Vector3 spin_axis       # body x axis in the inertial frame [unit vector]
float64 nutation_angle            # angle between body x and the angular momentum [rad]
float64 spin_axis_offset          # angle between body x now and body x at t = 0 [rad]

float64 energy                    # kinetic plus spring potential energy [J]
float64 angular_momentum          # |H| about the pivot (or system centre of mass) [N m s]
geometry_msgs/Vector3 angular_momentum_body  # H in body axes [N m s]
geometry_msgs/Vector3 external_torque        # torque being applied, body axes [N m]

uint8 contact                     # CONTACT_*
uint32 contact_count              # end-stop impacts since start or reset [1]
uint8 status                      # STATUS_* bits
