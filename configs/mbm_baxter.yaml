# CHOMP vs STOMP on MotionBenchMaker Baxter problems (both arms, 14 joints): the same config
# as mbm_panda.yaml but for its paths. The robot files (baxter_spherized.urdf, baxter.srdf)
# are in the scene folder's parent; requests name joints the model does not move (head,
# fingers), which are ignored.
#   chomp-jax run configs/mbm_baxter.yaml --out runs/mbm_baxter
# All three levels: --set problems.path=data:motionbenchmaker/baxter --set problems.limit=null
problems:
  kind: mbm
  path: data:motionbenchmaker/baxter/bookshelf_tall_easy
  limit: 10
robot:
  path: null          # null: the folder holding the scene folders (baxter/)
backend: spheres
num_waypoints: 32
num_seeds: 16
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
