# One point of a track plan. SI units, REP 103 axes (x forward, y left), track frame "track":
# origin at the track's lower-left corner, X along the 175 m side, Y along the 70 m side.
float64 t_s            # time since plan start [s]
float64 x_m            # position X in the track frame [m]
float64 y_m            # position Y in the track frame [m]
float64 psi_rad        # heading, counter-clockwise from +X [rad]
float64 v_mps          # speed [m/s]
float64 ax_mps2        # longitudinal acceleration [m/s^2]
float64 ay_mps2        # lateral acceleration [m/s^2]
float64 curvature_1pm  # path curvature [1/m]
bool stop              # true where the plan holds a standstill
