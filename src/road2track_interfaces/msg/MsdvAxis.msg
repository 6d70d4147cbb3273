# Running motion sickness dose value of one axis (ISO 2631-1:1997).
string axis          # x, y, z, roll, pitch, yaw
string weighting     # wf, wd, wk, none
float64 k            # multiplying factor k_i used in MSDV_total
float64 msdv         # [m/s^1.5] translational, [rad/s^1.5] rotational
float64 rms          # weighted rms [m/s^2] or [rad/s^2]
