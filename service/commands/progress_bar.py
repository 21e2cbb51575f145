"""A progress bar on the terminal for the long commands (``knotwork convert``).

:class:`ProgressBar` is a ``progress(fraction, stage, phase)`` callable like
the one a job's task gets (:mod:`service.progress`): it redraws one line,
``phase [#####.....]  45 %  stage``, on its stream when that stream is a
terminal, and does nothing at all otherwise (a pipe or a file gets only
what the command prints itself). The fraction never goes back.
"""

from __future__ import annotations

import shutil
from typing import TextIO

#: Characters of the bar itself.
BAR_WIDTH = 24


class ProgressBar:
    """``bar(fraction, stage="", phase="")`` redraws; ``bar.close()`` ends the line (once something was drawn).

    Parameters
    ----------
    stream : text stream
        Where the bar goes (standard error: standard output carries the command's report).
    enabled : bool or None
        None: only when ``stream.isatty()``.
    """

    def __init__(self, stream: TextIO, enabled: bool | None = None) -> None:
        self.stream = stream
        if enabled is None:
            try:
                enabled = bool(stream.isatty())
            except (AttributeError, ValueError):  # a closed or odd stream: no bar
                enabled = False
        self.enabled = enabled
        self.fraction = 0.0
        self.phase = ""
        self.drawn = False

    def __call__(self, fraction: float, stage: str = "", phase: str = "") -> None:
        if not self.enabled:
            return
        self.fraction = max(self.fraction, min(max(float(fraction), 0.0), 1.0))
        self.phase = phase or self.phase
        filled = int(round(self.fraction * BAR_WIDTH))
        line = f"{self.phase:<5} [{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {self.fraction * 100:3.0f} %  {stage}"
        width = max(shutil.get_terminal_size((80, 24)).columns - 1, 20)
        self.stream.write("\r" + line[:width].ljust(width))
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line, so what is printed next starts on its own line."""
        if self.enabled and self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False
