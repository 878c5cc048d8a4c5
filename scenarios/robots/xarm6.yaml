# UFactory xArm 6, standard DH from the xArm user manual (d1 = 267 mm, a2 = 289.48866 mm with
# theta offset -79.34995 deg, a3 = 77.5 mm with +79.34995 deg, d4 = 342.5 mm, a5 = 76 mm,
# d6 = 97 mm; alpha = -90, 0, -90, 90, -90, 0 deg). Limits from the manual.
# Angles in degrees, lengths in metres; `deviation` = this unit minus the datasheet.
name: xarm6
source: "UFactory xArm 6 user manual, kinematic parameters (standard DH)"
base: [0, 0, 0, 0, 0, 0]
flange_radius: 0.035
links:
  - {d: 0.267,  a: 0,          alpha_deg: -90, theta_offset_deg: 0,         lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 0,   radius: 0.05,
     deviation: {d: -0.0018, a: 0.0013, alpha_deg: 0.14, theta_offset_deg: 0.16}}
  - {d: 0,      a: 0.28948866, alpha_deg: 0,   theta_offset_deg: -79.34995, lower_deg: -118, upper_deg: 120, max_velocity_deg: 180, home_deg: -25, radius: 0.045,
     deviation: {d: 0.0021, a: 0.0029, alpha_deg: -0.18, theta_offset_deg: -0.22}}
  - {d: 0,      a: 0.0775,     alpha_deg: -90, theta_offset_deg: 79.34995,  lower_deg: -225, upper_deg: 11,  max_velocity_deg: 180, home_deg: -60, radius: 0.045,
     deviation: {d: -0.0016, a: -0.0022, alpha_deg: 0.2, theta_offset_deg: 0.19}}
  - {d: 0.3425, a: 0,          alpha_deg: 90,  theta_offset_deg: 0,         lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 105,   radius: 0.04,
     deviation: {d: 0.0025, a: 0.0012, alpha_deg: -0.15, theta_offset_deg: -0.12}}
  - {d: 0,      a: 0.076,      alpha_deg: -90, theta_offset_deg: 0,         lower_deg: -97,  upper_deg: 180, max_velocity_deg: 180, home_deg: 35,  radius: 0.04,
     deviation: {d: -0.0014, a: 0.0017, alpha_deg: 0.16, theta_offset_deg: 0.24}}
  - {d: 0.097,  a: 0,          alpha_deg: 0,   theta_offset_deg: 0,         lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 0,   radius: 0.035,
     deviation: {d: 0.0012, a: -0.0011, alpha_deg: -0.12, theta_offset_deg: -0.28}}
