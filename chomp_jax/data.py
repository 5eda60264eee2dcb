"""Where the data sets live.

The root folder (holding ``motionbenchmaker/``) is taken from the environment variable
``CHOMP_JAX_DATA``; without it, ``../shared/data`` relative to the repository root is used
when it exists. ``InputError`` is the one-line error of a bad user data file (robot, scene or
request), raised by the loaders and reported by the command line with exit status 2.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "CHOMP_JAX_DATA"
"""Environment variable naming the data root."""

_DEFAULT = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


def data_root() -> Path:
    """Return the data root folder.

    Returns:
      ``$CHOMP_JAX_DATA`` if set, else ``<repo>/../shared/data``.

    Raises:
      FileNotFoundError: if the chosen folder does not exist (the message names the
        environment variable).

    """
    env = os.environ.get(ENV_VAR)
    if env:
        root = Path(env).expanduser()
        if not root.is_dir():
            raise FileNotFoundError(f"{ENV_VAR}={env!r} is not a directory")
        return root
    if _DEFAULT.is_dir():
        return _DEFAULT
    raise FileNotFoundError(
        f"no data folder found: set the environment variable {ENV_VAR} to the folder that "
        f"holds 'motionbenchmaker/' (default {_DEFAULT} does not exist)"
    )


def mbm_root() -> Path:
    """Return the MotionBenchMaker folder ``<data_root>/motionbenchmaker``.

    Raises:
      FileNotFoundError: if it is missing (the message names ``CHOMP_JAX_DATA``).

    """
    root = data_root() / "motionbenchmaker"
    if not root.is_dir():
        raise FileNotFoundError(
            f"{root} does not exist: set {ENV_VAR} to the folder that holds 'motionbenchmaker/'"
        )
    return root


class InputError(ValueError):
    """Bad content of a user's data file (robot, scene or request file).

    The message is one line: ``FILE: WHERE: what is wrong``.

    Attributes:
      file: the file (or folder), or None.
      where: the object, key or field inside it (e.g. ``collision object 'box_1'``), or
        None.
      message: what is wrong.

    """

    def __init__(self, message: str, *, file: str | os.PathLike[str] | None = None,
                 where: str | None = None):
        self.file = None if file is None else os.fspath(file)
        self.where = where
        self.message = message
        parts = [p for p in (self.file, where, message) if p]
        super().__init__(": ".join(parts))
