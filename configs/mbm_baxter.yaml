# CHOMP vs STOMP on MotionBenchMaker Baxter problems (both arms, 14 joints): the same config
# as mbm_panda.yaml but for its paths and its timing section. The robot files (baxter_spherized.urdf, baxter.srdf)
# are in the scene folder's parent; requests name joints the model does not move (head,
# fingers), which are ignored.
#   chomp-jax run configs/mbm_baxter.yaml --out runs/mbm_baxter
# No `timing` section (unlike mbm_panda.yaml): the URDF gives the Baxter's velocity limits, but
# there is no source for its acceleration and jerk limits, and none is guessed. To time the
# Baxter's trajectories anyway, give them: --set timing.enabled=true
# --set timing.acceleration=<rad/s^2> --set timing.jerk=<rad/s^3, or .inf for none>.
# All three levels: --set problems.path=data:motionbenchmaker/baxter --set problems.limit=null
problems:
  kind: mbm
  path: data:motionbenchmaker/baxter/bookshelf_tall_easy
  limit: 10
robot:
  path: null          # null: the folder holding the scene folders (baxter/)
backend: spheres
num_waypoints: 32
num_seeds: 8
batch_size: 1
seed: 0
out: runs/mbm_baxter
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
