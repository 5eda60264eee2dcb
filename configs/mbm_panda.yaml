# CHOMP vs STOMP on MotionBenchMaker Panda problems. The robot files (panda_spherized.urdf,
# panda.srdf) are in the scene folder's parent. `data:` paths are relative to the data root
# ($CHOMP_JAX_DATA, default ../shared/data next to the repository).
#   chomp-jax run configs/mbm_panda.yaml --set problems.path=data:motionbenchmaker/panda/box \
#       --set problems.limit=10 --out runs/mbm_panda
# All three scenes: --set problems.path=data:motionbenchmaker/panda --set problems.limit=null
problems:
  kind: mbm
  path: data:motionbenchmaker/panda/box
  limit: 10
robot:
  path: null          # null: the folder holding the scene folders (panda/)
backend: spheres
num_waypoints: 32
num_seeds: 8
batch_size: 1
seed: 0
out: runs/mbm_panda
planners:
  - name: chomp
    obstacle_weight: 1000.0
    clearance: 0.1
    max_update: 0.1
    num_iterations: 200
  - name: stomp
    obstacle_weight: 1000.0
    clearance: 0.1
    num_iterations: 200
timing:               # every returned trajectory timed (trajectories.npz, chomp-jax export)
  enabled: true
  limits: limits/panda.yaml   # acceleration, jerk (Franka's datasheet); velocity: the URDF
  dt: 0.01            # control period (s)
