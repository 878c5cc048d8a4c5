# Universal Robots UR5, standard DH after ros-industrial ur_kin (d1 = 0.089159, a2 = -0.425,
# a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823; alpha = 90, 0, 0, 90, -90, 0 deg).
# Angles in degrees, lengths in metres. `deviation` is how this (simulated) unit differs from
# the datasheet: a few millimetres and a fraction of a degree per link.
name: ur5
source: "ros-industrial universal_robot ur_kin.cpp (UR5)"
base: [0, 0, 0, 0, 0, 0]
flange_radius: 0.032
links:
  - {d: 0.089159, a: 0,        alpha_deg: 90,  lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 0,    radius: 0.06,
     deviation: {d: 0.0021, a: 0.0012, alpha_deg: 0.15, theta_offset_deg: -0.12}}
  - {d: 0,        a: -0.425,   alpha_deg: 0,   lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: -85, radius: 0.055,
     deviation: {d: -0.0015, a: -0.0032, alpha_deg: -0.2, theta_offset_deg: 0.25}}
  - {d: 0,        a: -0.39225, alpha_deg: 0,   lower_deg: -180, upper_deg: 180, max_velocity_deg: 180, home_deg: -110,  radius: 0.045,
     deviation: {d: 0.0018, a: 0.0027, alpha_deg: 0.12, theta_offset_deg: -0.18}}
  - {d: 0.10915,  a: 0,        alpha_deg: 90,  lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: -155,  radius: 0.04,
     deviation: {d: -0.0024, a: 0.0011, alpha_deg: -0.17, theta_offset_deg: 0.21}}
  - {d: 0.09465,  a: 0,        alpha_deg: -90, lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: -35,  radius: 0.04,
     deviation: {d: 0.0016, a: -0.0019, alpha_deg: 0.22, theta_offset_deg: -0.14}}
  - {d: 0.0823,   a: 0,        alpha_deg: 0,   lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 65,    radius: 0.035,
     deviation: {d: -0.0013, a: 0.0014, alpha_deg: -0.1, theta_offset_deg: 0.3}}
