# IIT HyQ (example-robot-data URDF; legs lf, rf, lh, rh mapped to FL, FR, RL, RR; its .dae collision meshes are dropped, MuJoCo cannot read them). Every number not listed is derived from the model (docs/robots.md).
name: hyq
source: example_robot_data
model: hyq_description/robots/hyq_no_sensors.urdf
joints: [lf_haa_joint, lf_hfe_joint, lf_kfe_joint, rf_haa_joint, rf_hfe_joint, rf_kfe_joint, lh_haa_joint, lh_hfe_joint, lh_kfe_joint, rh_haa_joint, rh_hfe_joint, rh_kfe_joint]
feet: [lf_foot, rf_foot, lh_foot, rh_foot]
