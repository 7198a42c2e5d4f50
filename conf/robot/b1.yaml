# Unitree B1 (example-robot-data URDF, converted for MuJoCo with MjSpec). Every number not listed is derived from the model (docs/robots.md).
name: b1
source: example_robot_data
model: b1_description/urdf/b1.urdf
joints: [FL_hip_joint, FL_thigh_joint, FL_calf_joint, FR_hip_joint, FR_thigh_joint, FR_calf_joint, RL_hip_joint, RL_thigh_joint, RL_calf_joint, RR_hip_joint, RR_thigh_joint, RR_calf_joint]
feet: [FL_foot, FR_foot, RL_foot, RR_foot]
