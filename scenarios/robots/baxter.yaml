# Rethink Robotics Baxter, left arm (7 joints s0 s1 e0 e1 w0 w1 w2), standard DH after
# Ju, Yang & Ma, "Kinematics modeling and experimental verification of Baxter robot" (2014/15):
# d1 = 0.27035, a1 = 0.069; d3 = 0.36435, a3 = 0.069; d5 = 0.37429, a5 = 0.010; d7 = 0.229525;
# alpha = -90, 90, -90, 90, -90, 90, 0 deg; theta offset of joint 2 = +90 deg. Limits from
# Rethink's hardware specification. The arm is mounted on a pedestal (base pose below).
# Angles in degrees, lengths in metres; `deviation` = this unit minus the datasheet.
name: baxter
source: "Ju, Yang, Ma: Kinematics modeling and experimental verification of Baxter robot (left arm)"
base: [0, 0, 0.8, 0, 0, 0]
flange_radius: 0.035
links:
  - {d: 0.27035,  a: 0.069, alpha_deg: -90, theta_offset_deg: 0,  lower_deg: -97.49, upper_deg: 97.49,  max_velocity_deg: 115, home_deg: 0,   radius: 0.06,
     deviation: {d: 0.0019, a: -0.0014, alpha_deg: 0.13, theta_offset_deg: -0.17}}
  - {d: 0,        a: 0,     alpha_deg: 90,  theta_offset_deg: 90, lower_deg: -123,   upper_deg: 60,     max_velocity_deg: 115, home_deg: -25, radius: 0.06,
     deviation: {d: -0.0012, a: 0.0021, alpha_deg: -0.16, theta_offset_deg: 0.2}}
  - {d: 0.36435,  a: 0.069, alpha_deg: -90, theta_offset_deg: 0,  lower_deg: -174.99, upper_deg: 174.99, max_velocity_deg: 115, home_deg: 45,  radius: 0.05,
     deviation: {d: 0.0024, a: 0.0015, alpha_deg: 0.18, theta_offset_deg: 0.14}}
  - {d: 0,        a: 0,     alpha_deg: 90,  theta_offset_deg: 0,  lower_deg: -2.86,  upper_deg: 150,    max_velocity_deg: 115, home_deg: 100,  radius: 0.05,
     deviation: {d: 0.0013, a: -0.0018, alpha_deg: -0.12, theta_offset_deg: -0.22}}
  - {d: 0.37429,  a: 0.010, alpha_deg: -90, theta_offset_deg: 0,  lower_deg: -175.25, upper_deg: 175.25, max_velocity_deg: 230, home_deg: -75,  radius: 0.045,
     deviation: {d: -0.0021, a: 0.0012, alpha_deg: 0.15, theta_offset_deg: 0.18}}
  - {d: 0,        a: 0,     alpha_deg: 90,  theta_offset_deg: 0,  lower_deg: -90,    upper_deg: 120,    max_velocity_deg: 230, home_deg: -60,  radius: 0.045,
     deviation: {d: 0.0011, a: 0.0016, alpha_deg: -0.2, theta_offset_deg: -0.15}}
  - {d: 0.229525, a: 0,     alpha_deg: 0,   theta_offset_deg: 0,  lower_deg: -175.25, upper_deg: 175.25, max_velocity_deg: 230, home_deg: -60,  radius: 0.04,
     deviation: {d: 0.0017, a: -0.0013, alpha_deg: 0.11, theta_offset_deg: 0.26}}
