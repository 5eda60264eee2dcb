# Acceleration and jerk limits of the Franka Emika Panda, joints 1-7 (Franka's datasheet,
# "Robot and interface specifications"). Velocity limits come from the URDF
# (<limit velocity=...>); a `velocity:` section here would override them.
#
# Schema (read by chomp_jax.timing.load_limits):
#   <kind>:            one of velocity, acceleration, jerk (each optional)
#     <joint name>: <value>      per joint name, in rad/s, rad/s^2, rad/s^3 (m/... for
#                                prismatic joints); .inf states "unbounded" explicitly
#   or
#   <kind>: [v1, v2, ...]        one value per joint, in the loader's joint order
#   or
#   <kind>: <value>              one value for every joint
acceleration:
  panda_joint1: 15.0
  panda_joint2: 7.5
  panda_joint3: 10.0
  panda_joint4: 12.5
  panda_joint5: 15.0
  panda_joint6: 20.0
  panda_joint7: 20.0
jerk:
  panda_joint1: 7500.0
  panda_joint2: 3750.0
  panda_joint3: 5000.0
  panda_joint4: 6250.0
  panda_joint5: 7500.0
  panda_joint6: 10000.0
  panda_joint7: 10000.0
