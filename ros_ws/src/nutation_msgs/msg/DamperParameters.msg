# Physical parameters of a spinning body with a sliding mass-spring nutation damper,
# in SI units (REP 103). Body axes: x is the spin (symmetry) axis, the slider's rail
# is parallel to y and offset by slider_offset along x from the centre of mass.

uint8 MOUNT_PIVOT = 0   # body's centre of mass held fixed (the paper's spin table)
uint8 MOUNT_FREE = 1    # free-floating spacecraft: reduced mass m M / (m + M)

float64 inertia_spin          # Ix, about the spin axis x [kg m^2]
float64 inertia_transverse    # Iy, about body y [kg m^2]
float64 inertia_transverse_z  # Iz, about body z [kg m^2]; equal to Iy for the paper's model
float64 slider_mass           # m [kg]
float64 slider_offset         # a, centre of mass to the slider's neutral point along x [m]
float64 slider_stiffness      # K [N/m]
float64 slider_damping        # c, viscous coefficient [N s/m]
float64 slider_travel         # L, end stops at y = +-L [m]
float64 body_mass             # M [kg]; used with MOUNT_FREE only
float64 spin_rate             # p, nominal spin rate about x [rad/s]
uint8 mount                   # MOUNT_PIVOT or MOUNT_FREE

# The paper's dimensionless groups, derived from the values above.
float64 inertia_ratio         # sigma = Ix / Iy [1]
float64 mass_ratio            # mu = m a^2 / Iy [1]
float64 frequency_ratio       # omega_n / p, omega_n = sqrt(K / m) [1]
float64 damping_ratio         # lambda = c / (2 sqrt(K m)) [1]
