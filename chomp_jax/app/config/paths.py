"""Paths in configs: resolution, the ``data:`` prefix and MotionBenchMaker scene folders.

A path in a config file is relative to the file's folder, a path given with ``--set`` to the
working directory; ``data:x/y`` is ``x/y`` under the data root (``chomp_jax.data.data_root``).
"""

from __future__ import annotations

import os
import re

from chomp_jax.app.config.schema import Config, ConfigError
from chomp_jax.data import data_root

DATA_PREFIX = "data:"
"""Prefix of paths under the data root."""


def resolve_path(value: str, *, base_dir: str, key: str, file: str | None) -> str:
    """Return the normalised absolute path that a config value names.

    Args:
      value: the path as written (``data:...``, absolute, or relative; ``~`` is expanded).
      base_dir: the folder a relative path is relative to.
      key: dotted key of the value (for the error message).
      file: the config file (for the error message).

    Raises:
      ConfigError: a ``data:`` path without a data root.

    """
    if value.startswith(DATA_PREFIX):
        try:
            root = str(data_root())
        except FileNotFoundError as e:
            raise ConfigError(str(e), key=key, file=file) from None
        return os.path.normpath(os.path.join(root, value[len(DATA_PREFIX):].lstrip("/")))
    if os.path.isabs(value):
        return os.path.normpath(value)
    return os.path.normpath(os.path.join(base_dir, os.path.expanduser(value)))


def scene_folders(path: str) -> list[str]:
    """List the scene folders under ``path``: itself if it holds requests, else sub-folders."""
    def has_requests(p: str) -> bool:
        return any(re.fullmatch(r"scene\d+\.yaml", n) for n in os.listdir(p))

    if has_requests(path):
        return [path]
    return sorted(os.path.join(path, n) for n in os.listdir(path)
                  if os.path.isdir(os.path.join(path, n)) and
                  has_requests(os.path.join(path, n)))


def default_robot_path(scene_path: str) -> str:
    """Return the robot folder next to MotionBenchMaker scenes (holding the scene folders).

    Args:
      scene_path: a scene folder or a folder of scene folders.

    """
    return scene_path if scene_folders(scene_path) != [scene_path] else \
        os.path.dirname(os.path.normpath(scene_path))


def check_paths(cfg: Config, file: str | None) -> None:
    """Check that the scene folder and robot of an ``mbm`` config, and a limits file, exist.

    Raises:
      ConfigError: no scene folder given, no such folder, no scenes in it, no robot, or
        (with ``timing.enabled``) no file at ``timing.limits``.

    """
    if cfg.timing.enabled and cfg.timing.limits is not None and \
            not os.path.isfile(cfg.timing.limits):
        raise ConfigError(f"no such limits file: {cfg.timing.limits}", key="timing.limits",
                          file=file)
    if cfg.problems.kind != "mbm":
        return
    path = cfg.problems.path
    if path is None:
        raise ConfigError("kind 'mbm' needs a scene folder", key="problems.path", file=file)
    if not os.path.isdir(path):
        raise ConfigError(f"no such folder: {path}", key="problems.path", file=file)
    if not scene_folders(path):
        raise ConfigError(f"no sceneNNNN.yaml files in {path} or its sub-folders",
                          key="problems.path", file=file)
    robot = cfg.robot.path or default_robot_path(path)
    if not os.path.exists(robot):
        raise ConfigError(f"no such robot folder or file: {robot}", key="robot.path",
                          file=file)
