# ODRI Solo12 (example-robot-data URDF; hind legs HL, HR mapped to RL, RR). Every number not listed is derived from the model (docs/robots.md).
name: solo12
source: example_robot_data
model: solo_description/robots/solo12.urdf
joints: [FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE, HL_HAA, HL_HFE, HL_KFE, HR_HAA, HR_HFE, HR_KFE]
feet: [FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT]
# Model quirk: the URDF gives every joint an effort limit of 1000 N m; Solo12's motors (T-motor
# Antigravity 4004 with 9:1 belt reductions) give about 2.7 N m (Grimminger et al., RA-L 2020).
torques:
  limits: [2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7]
