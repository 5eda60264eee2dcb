import dataclasses
import os
import typing
from pathlib import Path

import pytest
import yaml

from chomp_jax.app.config import (
    PROBLEM_KINDS,
    Config,
    ConfigError,
    ProblemsConfig,
    backends,
    build_planner,
    config_from_dict,
    config_to_dict,
    dump_config,
    load_config,
    param_specs,
    planner_classes,
    problem_factories,
    schema_doc,
)
from chomp_jax.collision import BACKENDS
from chomp_jax.planners import PLANNERS
from chomp_jax.problems.builtin import FACTORIES

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = os.path.join(ROOT, "configs")


def write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


BASE = """
problems: {kind: seed_point2d}
planners:
  - {name: chomp, step_size: 0.2, num_iterations: 20}
  - {name: stomp, num_iterations: 20}
"""


def expect_error(tmp_path, text, key, *, overrides=(), fragment=None):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    msg = str(info.value)
    assert path in msg, msg
    if key is not None:
        assert info.value.key == key, msg
        assert f"'{key}'" in msg, msg
    if fragment is not None:
        assert fragment in msg, msg
    return msg


@pytest.mark.parametrize("name", sorted(n for n in os.listdir(CONFIGS) if n.endswith(".yaml")))
def test_shipped_configs_load(name):
    try:
        cfg = load_config(os.path.join(CONFIGS, name))
    except ConfigError as e:
        if "mbm" in name and "data" in str(e).lower():
            pytest.skip(f"no data folder: {e}")
        raise
    assert cfg.planners
    for pc in cfg.planners:
        build_planner(pc)


def test_defaults_filled_from_planner_classes(tmp_path):
    cfg = load_config(write(tmp_path, BASE))
    for pc in cfg.planners:
        cls = planner_classes()[pc.name]
        assert set(pc.params) == set(param_specs(cls))
        fields = {f.name for f in dataclasses.fields(cls)}
        assert set(pc.params) <= fields
    chomp = cfg.planner("chomp")
    assert chomp.params["step_size"] == 0.2
    assert chomp.params["num_iterations"] == 20
    planner = build_planner(chomp)
    assert planner.step_size == 0.2 and planner.num_iterations == 20
    # Static fields are marked static in the schema.
    specs = param_specs(planner_classes()["stomp"])
    assert specs["num_rollouts"].static and not specs["temperature"].static


def test_round_trip(tmp_path):
    cfg = load_config(write(tmp_path, BASE + "sweep: {grid: {step_size: [0.1, 0.2]}}\n"))
    again = config_from_dict(config_to_dict(cfg), file=cfg.source)
    assert again == cfg
    dumped = write(tmp_path, dump_config(cfg), "dumped.yaml")
    assert dataclasses.replace(load_config(dumped), source=cfg.source) == cfg
    assert isinstance(cfg, Config)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.seed = 3


def test_overrides(tmp_path):
    path = write(tmp_path, BASE)
    cfg = load_config(path, [
        "planners.chomp.step_size=1e-3",      # PyYAML reads 1e-3 as a string: still a float
        "planners.1.temperature=4",           # int accepted for a float
        "planners.stomp.num_rollouts=8",
        "num_seeds=2",
        "seed=7",
        "sweep.grid.obstacle_weight=[1, 2.5]",
        "solve_options.check_points=256",
        "out=some/dir",
    ])
    assert cfg.planner("chomp").params["step_size"] == 1e-3
    assert cfg.planner("stomp").params["temperature"] == 4.0
    assert isinstance(cfg.planner("stomp").params["temperature"], float)
    assert cfg.planner("stomp").params["num_rollouts"] == 8
    assert (cfg.num_seeds, cfg.seed, cfg.out) == (2, 7, "some/dir")
    assert cfg.sweep.grid == {"obstacle_weight": (1.0, 2.5)}
    assert cfg.solve_options["check_points"] == 256
    assert cfg.solve_options["check_resolution"] > 0  # defaults from solve's signature


def test_sweep_combinations(tmp_path):
    cfg = load_config(write(tmp_path, BASE + """
sweep:
  grid: {step_size: [0.1, 0.2, 0.3], obstacle_weight: [1.0, 2.0]}
"""))
    keys, combos = cfg.sweep.combinations()
    assert keys == ("step_size", "obstacle_weight")
    assert len(combos) == 6 and combos[1] == {"step_size": 0.1, "obstacle_weight": 2.0}
    assert cfg.sweep.shape() == (3, 2)
    cfg = load_config(write(tmp_path, BASE + """
sweep:
  planner: stomp
  grid:
    - {temperature: 1.0, noise_scale: 0.1}
    - {temperature: 5.0}
"""))
    keys, combos = cfg.sweep.combinations()
    assert keys == ("temperature", "noise_scale") and len(combos) == 2
    assert cfg.sweep.shape() is None


def test_missing_file(tmp_path):
    path = str(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert path in str(info.value) and "not found" in str(info.value)


def test_invalid_yaml(tmp_path):
    expect_error(tmp_path, "problems: [unclosed\n", None, fragment="not valid YAML")


@pytest.mark.parametrize("text,overrides,key,fragment", [
    (BASE + "num_seed: 3\n", (), "num_seed", "did you mean 'num_seeds'"),
    (BASE.replace("kind: seed_point2d", "kind: seed_point2d, lmit: 3"), (), "problems.lmit",
     "unknown key"),
    (BASE.replace("step_size: 0.2", "stepsize: 0.2"), (), "planners.0.stepsize",
     "did you mean 'step_size'"),
    (BASE, ("planners.chomp.stepsize=0.1",), "planners.chomp.stepsize", "unknown key"),
    (BASE, ("sweep.grid.variant=[optax]",), "sweep.grid.variant", "static"),
    (BASE, ("sweep.space.num_iterations=[1, 2]", "sweep.search=random", "sweep.grid=null"),
     "sweep.space.num_iterations", "static"),
    (BASE, ("sweep.grid.temp=[1, 2]",), "sweep.grid.temp", "unknown key"),
    (BASE, ("sweep.chunksize=4",), "sweep.chunksize", "unknown key"),
    (BASE, ("solve_options.check_pts=4",), "solve_options.check_pts", "unknown key"),
    (BASE, ("problems.options.radius=1.0",), "problems.options.radius", "unknown key"),
    (BASE.replace("name: stomp", "name: rrt"), (), "planners.1.name", "unknown planner"),
])
def test_unknown_keys(tmp_path, text, overrides, key, fragment):
    expect_error(tmp_path, text, key, overrides=overrides, fragment=fragment)


@pytest.mark.parametrize("text,overrides,key", [
    (BASE + "num_seeds: four\n", (), "num_seeds"),
    (BASE + "num_seeds: 2.5\n", (), "num_seeds"),
    (BASE + "num_seeds: true\n", (), "num_seeds"),
    (BASE + "x64: 1\n", (), "x64"),
    (BASE + "out: [a, b]\n", (), "out"),
    (BASE + "problems: 3\n", (), "problems"),
    (BASE.replace("seed_point2d}", "maze}"), (), "problems.kind"),
    (BASE.replace("step_size: 0.2", "step_size: fast"), (), "planners.0.step_size"),
    (BASE.replace("step_size: 0.2", "step_size: true"), (), "planners.0.step_size"),
    (BASE.replace("num_iterations: 20}", "num_iterations: 2.5}"), (),
     "planners.0.num_iterations"),
    (BASE, ("planners.chomp.variant=3",), "planners.chomp.variant"),
    (BASE, ("planners.stomp.num_rollouts=many",), "planners.stomp.num_rollouts"),
    (BASE, ("num_waypoints=2",), "num_waypoints"),
    (BASE, ("sweep.grid.step_size=0.1",), "sweep.grid.step_size"),
    (BASE, ("sweep.grid.step_size=[0.1, x]",), "sweep.grid.step_size.1"),
    (BASE, ("backend=bvh",), "backend"),
    (BASE, ("solve_options.check_points=1.5",), "solve_options.check_points"),
    (BASE, ("planners.5.step_size=1",), "planners.5"),
    (BASE, ("planners.rrt.step_size=1",), "planners.rrt"),
    (BASE, ("num_seeds.x=1",), "num_seeds"),
])
def test_wrong_types(tmp_path, text, overrides, key):
    expect_error(tmp_path, text, key, overrides=overrides)


def test_bad_set_syntax(tmp_path):
    expect_error(tmp_path, BASE, None, overrides=("num_seeds",), fragment="dotted.key=value")


def test_duplicate_labels(tmp_path):
    text = BASE.replace("name: stomp", "name: chomp")
    expect_error(tmp_path, text, "planners", fragment="unique")
    text = text.replace("name: chomp, num", "name: chomp, label: b, num")
    cfg = load_config(write(tmp_path, text))
    assert [p.label for p in cfg.planners] == ["chomp", "b"]


def test_missing_paths(tmp_path):
    text = "problems: {kind: mbm, path: no/such/folder}\n"
    msg = expect_error(tmp_path, text, "problems.path", fragment="no such folder")
    assert os.path.join(str(tmp_path), "no/such/folder") in msg
    expect_error(tmp_path, "problems: {kind: mbm}\n", "problems.path")
    scenes = tmp_path / "scenes" / "box"
    scenes.mkdir(parents=True)
    (scenes / "scene0001.yaml").write_text("{}")
    text = "problems: {kind: mbm, path: scenes/box}\nrobot: {path: robots/missing}\n"
    expect_error(tmp_path, text, "robot.path", fragment="no such robot")
    # Paths in the file are relative to the file; the scene folder's parent is the robot.
    cfg = load_config(write(tmp_path, "problems: {kind: mbm, path: scenes/box}\n"))
    assert cfg.problems.path == str(scenes)



def test_set_paths_are_relative_to_cwd(tmp_path, monkeypatch):
    scenes = tmp_path / "scenes" / "box"
    scenes.mkdir(parents=True)
    (scenes / "scene0001.yaml").write_text("{}")
    path = write(tmp_path, "problems: {kind: mbm, path: scenes/box}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    with pytest.raises(ConfigError) as info:
        load_config(path, ["problems.path=scenes/box"])
    assert info.value.key == "problems.path"
    cfg = load_config(path, ["problems.path=../scenes/box"])
    assert cfg.problems.path == str(scenes)


def test_invalid_planner_values_rejected_by_core(tmp_path):
    # Type-correct but not positive: the core's validation is reached through the CLI (see
    # test_cli); the loader itself accepts any float.
    cfg = load_config(write(tmp_path, BASE), ["planners.chomp.step_size=-1"])
    assert cfg.planner("chomp").params["step_size"] == -1.0


def test_schema_doc_lists_every_key():
    doc = schema_doc()
    for key in ("problems.kind", "problems.path", "problems.limit", "robot.path", "backend",
                "planners", "num_waypoints", "num_seeds", "batch_size", "seed", "out", "x64",
                "sweep.grid", "sweep.chunk_size", "solve_options"):
        assert f"`{key}`" in doc
    for cls in planner_classes().values():
        for name in param_specs(cls):
            assert f"`{name}`" in doc
    # Every table row has the same number of cells (no unescaped pipes).
    for block in doc.split("\n\n"):
        rows = [r for r in block.splitlines() if r.startswith("|")]
        counts = {r.replace("\\|", "").count("|") for r in rows}
        assert len(counts) <= 1, block


def test_yaml_safe_dump_round_trip_of_shipped(tmp_path):
    cfg = load_config(os.path.join(CONFIGS, "sweep_point2d.yaml"))
    data = yaml.safe_load(dump_config(cfg))
    assert data["sweep"]["grid"]["step_size"] == list(cfg.sweep.grid["step_size"])
    assert len(cfg.sweep.combinations()[1]) == 64


def test_schema_doc_constant():
    from chomp_jax.app import config

    assert config.SCHEMA_DOC == schema_doc()


def test_data_prefix(tmp_path, monkeypatch):
    root = tmp_path / "data"
    scene = root / "motionbenchmaker" / "panda" / "box"
    scene.mkdir(parents=True)
    (scene / "scene0001.yaml").write_text("{}")
    monkeypatch.setenv("CHOMP_JAX_DATA", str(root))
    text = "problems: {kind: mbm, path: 'data:motionbenchmaker/panda/box'}\n"
    cfg = load_config(write(tmp_path, text))
    assert cfg.problems.path == str(scene)
    monkeypatch.setenv("CHOMP_JAX_DATA", str(tmp_path / "nowhere"))
    expect_error(tmp_path, text, "problems.path", fragment="CHOMP_JAX_DATA")


def test_kinds_backends_and_planners_come_from_their_tables():
    assert PROBLEM_KINDS == (*FACTORIES, "mbm")
    kind = typing.get_type_hints(ProblemsConfig)["kind"]
    assert typing.get_args(kind) == PROBLEM_KINDS
    assert problem_factories() is FACTORIES
    assert backends() is BACKENDS
    assert planner_classes() is PLANNERS
    doc = schema_doc()
    assert " \\| ".join(map(repr, PROBLEM_KINDS)) in doc  # pipes escaped in the table
    assert " \\| ".join(map(repr, BACKENDS)) in doc
    for name in PLANNERS:
        assert f"### Planner `{name}`" in doc


def test_robot_configs_differ_only_in_paths():
    """One config serves every robot: the Panda and Baxter MBM configs differ in paths only,
    and in timing: the Panda's limits file exists, the Baxter has no acceleration limits."""

    root = Path(__file__).resolve().parents[1] / "configs"
    a = yaml.safe_load((root / "mbm_panda.yaml").read_text())
    b = yaml.safe_load((root / "mbm_baxter.yaml").read_text())
    timing = a.pop("timing")
    assert timing["enabled"] and (root / timing["limits"]).is_file()
    assert "timing" not in b
    for cfg in (a, b):
        cfg["problems"].pop("path")
        cfg.pop("out")
    assert a == b
