"""The config schema: frozen dataclasses whose field metadata documents every key.

Each field carries its meaning (``doc``) and its checks in its metadata: ``minimum`` (a lower
bound), ``positive`` (must be > 0), ``path`` (a path, resolved against the config file's
folder) and ``internal`` (filled in by the loader, not a config key). The loader (``build``)
and the Markdown renderer (``doc``) both walk these fields.

The allowed values of ``problems.kind``, ``backend`` and the planner names come from their one
table each: ``chomp_jax.problems.builtin.FACTORIES`` (plus ``mbm``),
``chomp_jax.collision.BACKENDS`` and ``chomp_jax.planners.PLANNERS``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

from chomp_jax.collision import BACKENDS, DEFAULT_BACKEND
from chomp_jax.planners import PLANNERS
from chomp_jax.planners.grid import grid_combinations
from chomp_jax.problems.builtin import FACTORIES
from chomp_jax.solver.solve import POLISH_BLOCKS

PROBLEM_KINDS: tuple[str, ...] = (*FACTORIES, "mbm")
"""Values of ``problems.kind``: the built-in problem factories, then MotionBenchMaker scenes."""


class ConfigError(ValueError):
    """An invalid config: names the offending key (or path) and the file.

    Attributes:
      message: what is wrong.
      key: dotted key of the offending entry, or None.
      file: the config file, or None.

    """

    def __init__(self, message: str, *, key: str | None = None, file: str | None = None):
        self.message = message
        self.key = key
        self.file = file
        where = file if file else "<config>"
        text = f"{where}: {message}" if key is None else f"{where}: key '{key}': {message}"
        super().__init__(text)


def _field(default: Any = MISSING, doc: str = "", **meta: Any) -> Any:
    """Make a dataclass field carrying its documentation (and checks) in its metadata."""
    metadata = {"doc": doc, **meta}
    if isinstance(default, dict | list):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass(frozen=True)
class ProblemsConfig:
    """Which problems to solve."""

    kind: Literal[PROBLEM_KINDS] = _field(
        "seed_point2d",
        "Problem set: `seed_point2d` (the lesson's 2-D example), `planar_arm` (built-in planar "
        "arm problem) or `mbm` (MotionBenchMaker scenes for a URDF robot).",
    )
    path: str | None = _field(
        None,
        "`mbm`: a scene folder (with `sceneNNNN.yaml`/`requestNNNN.yaml`) or a folder of scene "
        "folders (every one is loaded). Relative to the config file.",
        path=True,
    )
    limit: int | None = _field(
        None, "`mbm`: at most this many problems per scene (null: all).", minimum=1
    )
    options: dict[str, Any] = _field(
        {},
        "Keyword arguments of the built-in problem factory (`chomp_jax.problems.builtin`), "
        "checked against its signature.",
    )
    goal: Literal["joint", "pose"] = _field(
        "joint",
        "`mbm`: `joint` plans to each request's joint goal; `pose` plans to the pose of "
        "`robot.ee_link` at that joint goal (forward kinematics; a goal of several poses "
        "for several links), never seeing the joint goal. A request whose goal has only "
        "MoveIt `position_constraints`/`orientation_constraints` is a pose goal either way.",
    )
    position_tolerance: float = _field(
        1e-3, "`goal: pose`: largest distance (m) of the link from its goal position.",
        positive=True)
    orientation_tolerance: float = _field(
        1e-2, "`goal: pose`: largest rotation angle (rad) of the link from its goal "
        "orientation.", positive=True)


@dataclass(frozen=True)
class RobotConfig:
    """The robot for problem sets that load one from files."""

    path: str | None = _field(
        None,
        "`mbm`: robot folder (or URDF file); null: the folder that holds the scene folders. "
        "Relative to the config file.",
        path=True,
    )
    ee_link: str | tuple[str, ...] | None = _field(
        None,
        "`problems.goal: pose`: the link (or links, e.g. both hands) whose pose is the goal; "
        "null: the first link of each SRDF `end_effector` group.",
    )


@dataclass(frozen=True)
class PlannerConfig:
    """One planner: its class name, a label and every hyperparameter.

    Attributes:
      name: planner class key (a key of ``chomp_jax.planners.PLANNERS``).
      label: unique label used in results, plots and summaries (default: ``name``).
      params: every hyperparameter of the planner class (defaults filled in), by field name.

    """

    name: str
    label: str
    params: dict[str, Any]


SWEEP_SOLVE_KEYS = ("num_waypoints", "num_seeds")
"""Top-level config keys a sweep grid may hold (static: one compile per value)."""

SEARCHES = ("grid", "random", "tpe")
"""Values of ``sweep.search``."""


@dataclass(frozen=True)
class SweepConfig:
    """Hyperparameter combinations x problems, solved by a work queue of compiled batches."""

    planner: str | None = _field(
        None, "Label of the planner to sweep (null: the first planner)."
    )
    grid: dict[str, tuple[Any, ...]] | tuple[dict[str, Any], ...] = _field(
        {},
        "Either a mapping `hyperparameter: [values]` (the Cartesian product, first key "
        "slowest) or a list of mappings `{hyperparameter: value}` (explicit combinations). "
        "Traced (float) hyperparameters share one compile; integer static ones "
        "(`num_iterations`, `num_rollouts`, and the top-level `num_waypoints`, "
        "`num_seeds`) compile once per static combination, shared by its traced ones.",
    )
    chunk_size: int = _field(
        64,
        "Lanes of the compiled batch: (combination, problem) items solved side by side "
        "(fewer when a static combination has fewer items); every call has this many, the "
        "last padded.",
        minimum=1,
    )
    engine: Literal["queue", "vmap", "loop"] = _field(
        "loop",
        "`loop`: a Python loop over one compiled solve (the fastest on CPUs: "
        "`experiments/sweep_scale.py`); `queue`: `chunk_size` vmapped lanes, a lane whose "
        "item stopped refilled with the next item after every block "
        "(`chomp_jax.runtime.queue`); `vmap`: one vmapped solve per `chunk_size` items, "
        "which runs until its slowest item stops. All give the same results.",
    )
    executor: Literal["inprocess", "local", "ray"] = _field(
        "inprocess",
        "Where the tasks run: `inprocess` (this process), `local` (`workers` processes on "
        "this machine) or `ray` (`workers` Ray actors; `pip install 'chomp_jax[ray]'`). "
        "Workers keep their compiled functions and the persistent compilation cache across "
        "tasks; a dead worker's tasks are retried. `--executor` overrides it.",
    )
    workers: int = _field(
        2, "Worker processes or Ray actors (`executor` `local` / `ray`); `--workers`.",
        minimum=1)
    address: str | None = _field(
        None, "`executor: ray`: address of a running Ray cluster (null: start a local one "
        "with `workers` CPUs); `--address`.")
    task_size: int = _field(
        0, "(combination, problem) items per task sent to a worker (0: 4 x the lanes, and "
        "for `local` / `ray` at most a static combination's items / (4 x `workers`)); "
        "results stream back to the driver a task at a time.", minimum=0)
    max_retries: int = _field(
        3, "Times a task whose worker died is run again (on a new worker) before the sweep "
        "fails.", minimum=0)
    search: Literal["grid", "random", "tpe"] = _field(
        "grid",
        "`grid`: the combinations of `grid`; `random`: `trials` combinations drawn "
        "uniformly (log-uniformly for `log: true`) from `space`, seeded by `seed`; `tpe`: "
        "`trials` combinations proposed by Optuna's TPE sampler (`pip install "
        "'chomp_jax[search]'`), `batch` at a time, minimizing the objective (validated "
        "success rate first, median time to a valid trajectory second).",
    )
    space: dict[str, Any] = _field(
        {},
        "`random` / `tpe`: traced hyperparameter -> `[low, high]` or `{low: ..., high: ..., "
        "log: true}` (log scale; low > 0).",
    )
    trials: int = _field(16, "`random` / `tpe`: combinations to try.", minimum=1)
    batch: int = _field(
        4, "`tpe`: combinations proposed and solved per round (in parallel over the "
        "workers) before the sampler sees their results.", minimum=1)

    def combinations(self) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
        """Return the swept keys and the list of combinations of ``grid``, in order.

        Returns:
          ``(keys, combos)``: the swept hyperparameter names and one dict per combination.

        """
        if isinstance(self.grid, Mapping):
            if not self.grid:
                return (), []
            return tuple(self.grid), grid_combinations(self.grid)
        keys: list[str] = []
        for combo in self.grid:
            keys.extend(k for k in combo if k not in keys)
        return tuple(keys), [dict(c) for c in self.grid]

    def shape(self) -> tuple[int, ...] | None:
        """Return the grid shape for a Cartesian grid, None for an explicit list."""
        if isinstance(self.grid, Mapping):
            return tuple(len(v) for v in self.grid.values())
        return None


LimitValues = float | tuple[float, ...] | dict[str, float] | None
"""A limit override of ``timing``: null, one number for every joint, a list in joint order or
a mapping joint name -> number (the forms of ``chomp_jax.load_limits`` overrides)."""


@dataclass(frozen=True)
class TimingConfig:
    """Time parameterization of every returned trajectory (``solve(..., timing=...)``)."""

    enabled: bool = _field(
        False,
        "Time every returned trajectory (the C² spline through its waypoints, the curve the "
        "fine check validates) under the joint limits: `results.jsonl` gains the motion "
        "time and peak ratios, the run folder `trajectories.npz` (`chomp-jax export`) and, "
        "for arms, `timing.png`. Needs `solve_options.curve: spline`.",
    )
    limits: str | None = _field(
        None,
        "YAML file of acceleration and jerk limits (and velocity overrides), schema of "
        "`chomp_jax.load_limits` (e.g. `configs/limits/panda.yaml`). Relative to the config "
        "file. Velocity limits come from the robot's URDF (`mbm`); built-in problems have "
        "none, so there every limit comes from this file or the keys below.",
        path=True,
    )
    dt: float = _field(0.01, "Control period in seconds (0.001 works).", positive=True)
    max_duration: float = _field(
        10.0,
        "Seconds of samples kept per trajectory; a longer motion is truncated and marked "
        "`too_long` (`timing_status`).",
        positive=True,
    )
    velocity: LimitValues = _field(
        None,
        "Velocity limits overriding the URDF and `limits`: null, one number for every joint, "
        "a list in joint order or a mapping joint -> value (`.inf`: unbounded).",
    )
    acceleration: LimitValues = _field(
        None, "Acceleration limits overriding `limits` (same forms as `velocity`).")
    jerk: LimitValues = _field(
        None, "Jerk limits overriding `limits` (same forms; `.inf` turns the jerk limit off).")
    missing: Literal["error", "unbounded"] = _field(
        "error",
        "A limit that no source gives: `error` (a one-line error naming the joint) or "
        "`unbounded` (+inf, listed as unbounded; never a silent guess).",
    )


def default_planners() -> list[dict[str, Any]]:
    """Return the raw ``planners`` list of a config that gives none: one default CHOMP."""
    return [{"name": "chomp"}]


@dataclass(frozen=True)
class Config:
    """A whole experiment."""

    problems: ProblemsConfig = _field(ProblemsConfig(), "Problem set.")
    robot: RobotConfig = _field(RobotConfig(), "Robot files.")
    backend: str = _field(
        DEFAULT_BACKEND,
        "Collision backend handed to `solve` (" + " or ".join(f"`{b}`" for b in BACKENDS) + ").",
    )
    planners: tuple[PlannerConfig, ...] = _field(
        (),
        f"List of planners, each `{{name: {'|'.join(PLANNERS)}, label: ..., "
        "<hyperparameter>: value}`; hyperparameters not given take the planner class defaults "
        "(tables below).",
    )
    num_waypoints: int = _field(32, "Waypoints T per trajectory, start and goal included.",
                                minimum=3)
    num_seeds: int = _field(4, "Initial trajectories per problem; the best valid one wins.",
                            minimum=1)
    polish_blocks: int = _field(
        POLISH_BLOCKS,
        "Blocks (of `solve_options.check_every` iterations, default 5) that `solve` keeps "
        "optimizing after its first valid trajectory, within the planner's `num_iterations`; "
        "the valid trajectory of lowest objective seen is returned (never an invalid one). "
        "0: the first valid trajectory ends the solve. `results.jsonl` records "
        "`first_valid_cost`, `polished_blocks` and, when timed, `first_valid_duration_s`.",
        minimum=0,
    )
    batch_size: int = _field(
        1,
        "Problems per compiled (vmapped) call, rounded up to a multiple of the JAX device "
        "count (the batch is sharded over the devices); 0: all in one call. The last batch "
        "is padded. "
        "With 1, `solve_time_s` is each problem's own time and every problem stops as soon "
        "as it is solved; a vmapped batch runs until its slowest member stops (worth it on "
        "accelerators, not on a CPU).",
        minimum=0,
    )
    seed: int = _field(0, "Random seed; problem i gets key `fold_in(key(seed), i)`.")
    out: str = _field("runs/out", "Output folder (relative to the working directory).")
    x64: bool = _field(False, "Solve in float64 (`jax_enable_x64` for the run only).")
    warmup: bool = _field(
        True,
        "Run the first compiled call once, untimed, before timing (the first call of an "
        "executable carries a one-off overhead); turn off when one call is long.",
    )
    solve_options: dict[str, Any] = _field(
        {},
        "Other keyword options of `chomp_jax.solve` (e.g. `check_resolution`, `check_points`, "
        "`check_every`), checked against its signature; the resolved config lists them all.",
    )
    sweep: SweepConfig = _field(SweepConfig(), "Hyperparameter sweep (`chomp-jax sweep`).")
    timing: TimingConfig = _field(TimingConfig(), "Time parameterization (`chomp-jax run`).")
    source: str | None = _field(None, "The config file (filled in by the loader).",
                                internal=True)

    def planner(self, label: str | None = None) -> PlannerConfig:
        """Return the planner with this label (None: the first)."""
        if label is None:
            return self.planners[0]
        for p in self.planners:
            if p.label == label:
                return p
        raise KeyError(label)
