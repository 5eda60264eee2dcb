"""A minimal progress bar on stderr, shown only when stderr is a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """A one-line progress bar: ``label [#####.....] 5/10 2.3s``.

    Off (every method a no-op) when the stream is not a TTY, so logs and pipes stay clean.

    Args:
      total: number of steps.
      label: text in front of the bar.
      stream: where to draw (default ``sys.stderr``).
      enabled: force on/off; None means "when ``stream`` is a TTY".
      width: bar width in characters.

    """

    def __init__(self, total: int, label: str = "", *, stream: TextIO | None = None,
                 enabled: bool | None = None, width: int = 30):
        self.total = max(int(total), 0)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.width = width
        self.count = 0
        self.start = time.perf_counter()

    def __enter__(self) -> Progress:
        self._draw()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, n: int = 1, label: str | None = None) -> None:
        """Advance by ``n`` steps (and optionally change the label)."""
        self.count = min(self.count + n, self.total) if self.total else self.count + n
        if label is not None:
            self.label = label
        self._draw()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False

    def _draw(self) -> None:
        if not self.enabled:
            return
        frac = self.count / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r{self.label} [{bar}] {self.count}/{self.total} {elapsed:.1f}s\x1b[K")
        self.stream.flush()
