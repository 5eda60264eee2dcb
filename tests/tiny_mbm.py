"""Test support: a tiny robot folder and MotionBenchMaker-style scene folder, written to tmp.

The robot is a point on two slide joints (x, y) carrying one collision sphere, as a
spherized URDF: it loads through MuJoCo like any arm, compiles quickly and plans in
milliseconds. Each scene holds one sphere obstacle between the start and the goal. The
config's solves use the local seeds only (``seeding: local``, half the compile; the global
seeding stage is tested in tests/test_global_seeding.py, a CLI run with the default seeding
in tests/test_cli.py).
"""

from __future__ import annotations

from pathlib import Path

URDF = """<?xml version="1.0"?>
<robot name="slider2d">
  <link name="base"/>
  <link name="carriage">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="carriage"/><child link="tool"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
</robot>
"""

SCENE = """world:
  collision_objects:
    - id: ball
      primitive_poses:
        - position: [{x}, {y}, 0.0]
          orientation: [0, 0, 0, 1]
      primitives:
        - type: sphere
          dimensions: [0.3]
"""

REQUEST = """start_state:
  joint_state:
    name: [x, y, finger]
    position: [-1.0, {sy}, 0.0]
goal_constraints:
  - joint_constraints:
      - joint_name: x
        position: 1.0
      - joint_name: y
        position: {gy}
"""

CONFIG = """problems: {{kind: mbm, path: {scenes}}}
robot: {{path: {robot}}}
planners: [{{name: chomp, num_iterations: 30}}]
num_seeds: 2
num_waypoints: 16
warmup: false
solve_options: {{check_points: 128, seeding: local}}
"""


def write_robot(folder: Path) -> Path:
    """Write the robot folder (``slider2d_spherized.urdf``); return the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "slider2d_spherized.urdf").write_text(URDF)
    return folder


def write_scenes(folder: Path, n: int) -> Path:
    """Write ``n`` scene/request pairs (obstacle and endpoints varied); return the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(1, n + 1):
        dy = 0.05 * ((i % 7) - 3)
        (folder / f"scene{i:04d}.yaml").write_text(SCENE.format(x=0.0, y=dy))
        (folder / f"request{i:04d}.yaml").write_text(
            REQUEST.format(sy=0.02 * (i % 5), gy=-0.02 * (i % 3)))
    return folder


def write_setup(root: Path, n: int = 4) -> Path:
    """Write robot, scenes (``root/scenes/tiny``) and a config; return the config file."""
    robot = write_robot(root / "robot")
    write_scenes(root / "scenes" / "tiny", n)
    cfg = root / "tiny.yaml"
    cfg.write_text(CONFIG.format(scenes=root / "scenes", robot=robot))
    return cfg
