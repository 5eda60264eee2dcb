# CHOMP with its defaults on the two hard Panda scenes (cage, table_under_pick; problems
# 51-100 of each) with the global seeding stage (`solve_options.seeding: auto`), which gives
# seeds in the right homotopy class when the local seeds fail.
#   chomp-jax run configs/mbm_panda_hard.yaml --out runs/mbm_panda_cage
#   chomp-jax run configs/mbm_panda_hard.yaml \
#       --set problems.path=data:motionbenchmaker/panda/table_under_pick --out runs/mbm_panda_tup
problems:
  kind: mbm
  path: data:motionbenchmaker/panda/cage
  limit: null
robot:
  path: null          # null: the folder holding the scene folders (panda/)
backend: spheres
num_waypoints: 32
num_seeds: 16
batch_size: 1
seed: 0
out: runs/mbm_panda_hard
planners:
  - name: chomp
solve_options:
  seeding: auto       # local seeds first; a global path (batched RRT-Connect) when they fail
timing:               # every returned trajectory timed (trajectories.npz, chomp-jax export)
  enabled: true
  limits: limits/panda.yaml   # acceleration, jerk (Franka's datasheet); velocity: the URDF
  dt: 0.01            # control period (s)
