# How a station moves (added to the paper's CAM, after ETSI's high-frequency container).
# SI units; coop carries each as a scaled integer and rounds to its step.

float64 heading                    # rad, counter-clockwise from the site x axis, [0, 2 pi); step 0.1 degree
float64 speed                      # m/s along the heading, negative backwards, +-20; step 0.01
float64 yaw_rate                   # rad/s, positive counter-clockwise, +-2 pi; step 0.1 degree/s
float64 longitudinal_acceleration  # m/s^2, +-20; step 0.01
