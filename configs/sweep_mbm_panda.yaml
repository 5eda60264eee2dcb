# CHOMP hyperparameters on MotionBenchMaker Panda problems: step size x obstacle weight x
# clearance (4 x 4 x 2 = 32 combinations), every combination on every problem, on the
# refilling work queue (sweep.engine: queue). experiments/sweep_scale.py runs it on the
# three easy scenes (box, bookshelf_small, table_pick) and compares executors.
#   chomp-jax sweep configs/sweep_mbm_panda.yaml --set problems.limit=5 --out runs/sweep_panda
#   ... --executor local --workers 2       (or --executor ray)
problems:
  kind: mbm
  path: data:motionbenchmaker/panda/box
  limit: 10
robot:
  path: null
backend: spheres
num_waypoints: 32
num_seeds: 16
seed: 0
out: runs/sweep_mbm_panda
planners:
  - name: chomp
    obstacle_weight: 1000.0
    clearance: 0.1
    max_update: 0.1
    num_iterations: 200
timing:               # motion time of every valid trajectory (sweep.csv median_duration_s)
  enabled: true
  limits: limits/panda.yaml
  dt: 0.01
sweep:
  planner: chomp
  grid:
    step_size: [0.1, 0.2, 0.3, 0.5]
    obstacle_weight: [100.0, 300.0, 1000.0, 3000.0]
    clearance: [0.05, 0.1]
  chunk_size: 16
