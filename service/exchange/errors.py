"""The exchange layer's error (re-exported by :mod:`service.exchange`)."""

from __future__ import annotations


class ExchangeError(ValueError):
    """A file, format or option is wrong.

    ``message`` says what, ``field`` names where: ``"file"`` (the input
    bytes), ``"format"``, or an option name (``"schema"``, ``"unit"``,
    ``"tolerance"``, ...).
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field
