"""The one exception tree of ata-companion.

Everything the program raises on purpose derives from ``AtaError``, so a command line can
turn any of them into one clear line and an exit code instead of a traceback.
"""

from __future__ import annotations


_NO_VALUE = object()


class AtaError(Exception):
    """Root of every error ata-companion raises on purpose."""


class ConfigError(AtaError):
    """A mission file, key file or option is wrong; the message names where and what.

    ``key_path`` is the dotted path of the offending key (``"vehicle.max_speed_m_s"``) or the
    file, and ``value`` the value found there, so the user can fix it without reading code.
    """

    def __init__(self, key_path: str, problem: str, value: object = _NO_VALUE) -> None:
        self.key_path = key_path
        self.problem = problem
        self.value = None if value is _NO_VALUE else value
        shown = "" if value is _NO_VALUE else f" (got {value!r})"
        super().__init__(f"{key_path}: {problem}{shown}")


class LinkError(AtaError):
    """A link cannot be opened or used (bad URL, missing device, closed transport)."""


class CommandRejected(AtaError):
    """The autopilot refused a command (or never acknowledged it) after every retry."""

    def __init__(self, command: int, result: int | None, message: str) -> None:
        self.command = command
        self.result = result
        super().__init__(message)


def not_utf8(exc: UnicodeDecodeError) -> str:
    """``not UTF-8 text (byte 0xff at offset 0)``: where a file the user named stops being text."""
    return f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
