"""``chomp-jax view RUN_DIR``: open (or serve) the 3-D viewer of a run folder.

The viewer (``view/index.html``, ``app.view``) is written by every arm run. For a run folder
without it (a run of an older version) or with ``--rebuild``, it is built here from the
folder's ``config.yaml``, ``results.jsonl`` and ``trajectories.npz`` (the problems are
loaded again from the config's files; nothing is solved). The page works from disk, so by
default its ``file://`` address is opened in the default browser (and printed); ``--serve``
serves the run folder, and only it, over HTTP on 127.0.0.1 (another address only when given
with ``--host``) until Ctrl-C.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import sys
import urllib.parse
import webbrowser
from pathlib import Path
from typing import Any

from chomp_jax.app import trajectories, view
from chomp_jax.app.output import OutputError
from chomp_jax.app.view.page import FOLDER, MANIFEST


def rebuild(run_dir: str, filmstrips: bool = False) -> None:
    """Write ``view/`` (and, with ``filmstrips``, the filmstrips) of a finished run folder.

    Raises:
      OutputError: the folder is not a finished arm run (file and reason).
    """
    from chomp_jax.app import commands
    from chomp_jax.app.config import build_planner, load_config

    cfg_path = os.path.join(run_dir, "config.yaml")
    results = os.path.join(run_dir, "results.jsonl")
    for path in (cfg_path, results):
        if not os.path.isfile(path):
            raise OutputError(f"{path}: missing; RUN_DIR must be a folder of `chomp-jax run`")
    cfg = load_config(cfg_path)
    loaded = commands.load_problems(cfg)
    if loaded.valid is None:
        raise OutputError(f"{cfg_path}: none of the run's problems can be loaded again")
    if loaded.valid.robot.name == "point2d":
        raise OutputError(f"{run_dir}: a 2-D point run has no 3-D view (see trajectories.png)")
    with open(results, encoding="utf-8") as fh:
        records = [json.loads(line) for line in fh if line.strip()]
    tables = None
    npz = os.path.join(run_dir, trajectories.FILE)
    if os.path.isfile(npz):
        tables = trajectories.read_trajectories(npz)[0]
    solved = [r for r in records if r.get("trajectory") is not None]
    view.write_run_views(run_dir, loaded.valid, solved, tables,
                         [pc.label for pc in cfg.planners],
                         [build_planner(pc) for pc in cfg.planners],
                         f"chomp-jax run: {cfg.source}", filmstrips=filmstrips, summary=False)


def make_server(run_dir: str, host: str = "127.0.0.1", port: int = 0
                ) -> http.server.ThreadingHTTPServer:
    """An HTTP server of the files under ``run_dir`` only (no directory listings)."""

    class Handler(http.server.SimpleHTTPRequestHandler):
        def list_directory(self, path: Any) -> None:  # noqa: D102
            self.send_error(404, "no listing")
            return None

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002, D102
            pass

    handler = functools.partial(Handler, directory=os.path.abspath(run_dir))
    return http.server.ThreadingHTTPServer((host, port), handler)


def _problems(index: str) -> list[str]:
    with open(os.path.join(os.path.dirname(index), MANIFEST), encoding="utf-8") as fh:
        return [p["id"] for p in json.load(fh)["problems"]]


def view_command(run_dir: str, problem: str | None = None, serve: bool = False,
                 host: str = "127.0.0.1", port: int = 8000, open_browser: bool = True,
                 force: bool = False) -> int:
    """Run ``chomp-jax view``; returns the exit status.

    Raises:
      OutputError: no run folder, or an unknown ``problem`` (one line).
    """
    if not os.path.isdir(run_dir):
        raise OutputError(f"{run_dir}: no such folder")
    index = os.path.join(run_dir, FOLDER, "index.html")
    if force or not os.path.isfile(index):
        print(f"building {index} from the run's files ...", file=sys.stderr)
        rebuild(run_dir)
    fragment = ""
    if problem is not None:
        known = _problems(index)
        if problem not in known:
            shown = ", ".join(known[:5]) + (", ..." if len(known) > 5 else "")
            raise OutputError(f"--problem {problem!r}: not in this run ({shown})")
        fragment = "#" + urllib.parse.quote(problem, safe="")
    if not serve:
        url = Path(index).resolve().as_uri() + fragment
        print(url)
        if open_browser and not webbrowser.open(url):
            print("no browser found: open the address above", file=sys.stderr)
        return 0
    server = make_server(run_dir, host, port)
    url = f"http://{host}:{server.server_address[1]}/{FOLDER}/index.html{fragment}"
    print(f"serving {os.path.abspath(run_dir)} at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
