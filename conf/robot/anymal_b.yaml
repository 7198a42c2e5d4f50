# ANYbotics ANYmal B (example-robot-data URDF; legs LF, RF, LH, RH mapped to FL, FR, RL, RR). Every number not listed is derived from the model (docs/robots.md).
name: anymal_b
source: example_robot_data
model: anymal_b_simple_description/robots/anymal.urdf
joints: [LF_HAA, LF_HFE, LF_KFE, RF_HAA, RF_HFE, RF_KFE, LH_HAA, LH_HFE, LH_KFE, RH_HAA, RH_HFE, RH_KFE]
feet: [LF_FOOT, RF_FOOT, LH_FOOT, RH_FOOT]
