"""``chomp-jax view RUN_DIR``: open (or serve) the 3-D viewer of a run folder.

The viewer (``view.html``, ``app.view``) is written by every arm run. For a run folder
without it (a run of an older version) or with ``--rebuild``, it is built here from the
folder's ``config.yaml``, ``results.jsonl`` and ``trajectories.npz`` (the problems are
loaded again from the config's files; nothing is solved). The page works from disk, so by
default its ``file://`` address is opened in the default browser (and printed); ``--serve``
serves the run folder, and only it, over HTTP on 127.0.0.1 (another address only when given
with ``--host``) until Ctrl-C; ``--screenshot PNG`` saves a picture of the page (headless
Chromium, ``--at`` a fraction of the motion).
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import tempfile
import urllib.parse
import webbrowser
from pathlib import Path
from typing import Any

from chomp_jax.app import trajectories, view
from chomp_jax.app.output import OutputError
from chomp_jax.app.view.page import PAGE, read_manifest


def rebuild(run_dir: str, filmstrips: bool = False) -> None:
    """Write ``view.html`` (and, with ``filmstrips``, the filmstrips) of a finished run folder.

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
    view.write_run_views(
        run_dir,
        loaded.valid,
        solved,
        tables,
        [pc.label for pc in cfg.planners],
        [build_planner(pc) for pc in cfg.planners],
        f"chomp-jax run: {cfg.source}",
        filmstrips=filmstrips,
        summary=False,
    )


def make_server(
    run_dir: str, host: str = "127.0.0.1", port: int = 0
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


def chromium() -> str:
    """The Chromium (or Chrome) executable: ``$CHOMP_JAX_CHROMIUM``, else the first on PATH.

    Raises:
      OutputError: none found.
    """
    given = os.environ.get("CHOMP_JAX_CHROMIUM")
    for name in [given] if given else ["chromium", "chromium-browser", "google-chrome"]:
        path = shutil.which(name)
        if path:
            return path
    raise OutputError(
        "no Chromium found for --screenshot: install Debian's `chromium` (or "
        "set CHOMP_JAX_CHROMIUM to a Chrome or Chromium executable)"
    )


CHROMIUM_FLAGS = (
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
)
"""Headless Chromium flags of the viewer: software WebGL (SwiftShader), no network chatter."""


def screenshot(
    url: str, png: str, width: int = 1280, height: int = 800, timeout: float = 120.0
) -> None:
    """Save a picture of the viewer page with headless Chromium (software WebGL, no network).

    Raises:
      OutputError: no Chromium, or it wrote no picture (its last line of output).
    """
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            chromium(),
            "--headless",
            *CHROMIUM_FLAGS,
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--window-size={width},{height}",
            "--virtual-time-budget=10000",
            f"--screenshot={os.path.abspath(png)}",
            url,
        ]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise OutputError(f"--screenshot: Chromium took more than {timeout:.0f} s") from None
    if out.returncode != 0 or not os.path.isfile(png):
        last = (out.stderr.strip().splitlines() or [f"exit status {out.returncode}"])[-1]
        raise OutputError(f"--screenshot {png}: Chromium failed: {last}")


def _problems(page: str) -> list[str]:
    return [p["id"] for p in read_manifest(page)["problems"]]


def view_command(
    run_dir: str,
    problem: str | None = None,
    serve: bool = False,
    host: str = "127.0.0.1",
    port: int = 8000,
    open_browser: bool = True,
    force: bool = False,
    png: str | None = None,
    at: float | None = None,
) -> int:
    """Run ``chomp-jax view``; returns the exit status.

    Raises:
      OutputError: no run folder, or an unknown ``problem`` (one line).
    """
    if not os.path.isdir(run_dir):
        raise OutputError(f"{run_dir}: no such folder")
    index = os.path.join(run_dir, PAGE)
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
    query = "" if at is None else f"?t={at:g}"
    if png is not None:
        screenshot(Path(index).resolve().as_uri() + query + fragment, png)
        print(f"wrote {png}")
        return 0
    if not serve:
        url = Path(index).resolve().as_uri() + query + fragment
        print(url)
        if open_browser and not webbrowser.open(url):
            print("no browser found: open the address above", file=sys.stderr)
        return 0
    server = make_server(run_dir, host, port)
    url = f"http://{host}:{server.server_address[1]}/{PAGE}{query}{fragment}"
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
