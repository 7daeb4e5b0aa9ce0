"""The one exception tree of ata-companion.

Everything the program raises on purpose derives from ``AtaError``, so a command line can
turn any of them into one clear line and an exit code instead of a traceback.
"""

from __future__ import annotations


class AtaError(Exception):
    """Root of every error ata-companion raises on purpose."""


class ConfigError(AtaError):
    """A mission file, key file or option is wrong; the message names where and what.

    ``key_path`` is the dotted path of the offending key (``"vehicle.max_speed_m_s"``) and
    ``value`` the value found there, so the user can fix the file without reading code.
    """

    def __init__(self, key_path: str, value: object, problem: str) -> None:
        self.key_path = key_path
        self.value = value
        self.problem = problem
        super().__init__(f"{key_path}: {problem} (got {value!r})")


class LinkError(AtaError):
    """A link cannot be opened or used (bad URL, missing device, closed transport)."""


class CommandRejected(AtaError):
    """The autopilot refused a command (or never acknowledged it) after every retry."""

    def __init__(self, command: int, result: int | None, message: str) -> None:
        self.command = command
        self.result = result
        super().__init__(message)
