# A robot from its URDF: scenarios/robots/arm6.urdf (the UR5's link lengths, laid out the way
# ur_description writes them), the marker cube on its tool0 link, two cameras. The simulated
# robot, its true model and the calibrated baseline's nominal kinematics all come from the file.
# dvs collect scenarios/urdf_arm.yaml --samples 50 --out arm6.jsonl --truth-out arm6_truth.json
name: urdf_arm
description: "6-joint arm from a URDF (UR5 lengths), two 640x480 cameras, 3-tag marker cube on tool0"
seed: 7
world:
  # base: URDF's base_link faces the other way from ur_kin's base frame (turned 180 deg about z)
  robot: {urdf: robots/arm6.urdf, flange: tool0, home_deg: [0, -85, -110, -155, -35, 65], base: [0, 0, 0, 0, 0, 180]}
  marker: {cube_size: 0.09, tag_size: 0.075, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.745, -0.735, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.779, 0.243, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
