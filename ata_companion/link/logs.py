"""Log records that always say which aircraft they are about.

A fleet's logs end up interleaved (one journal, one SITL run); a record without the system id
is useless there. The id is learned from the autopilot after the logger is made, so the
adapter asks for it on every record.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, MutableMapping
from typing import Any


class SystemLogger(logging.LoggerAdapter):  # type: ignore[type-arg]
    """Prefixes every message with ``[sys N]`` and sets ``record.system_id``."""

    def __init__(self, logger: logging.Logger, system_id: Callable[[], int | None]) -> None:
        super().__init__(logger, {})
        self._system_id = system_id

    def process(self, msg: Any, kwargs: MutableMapping[str, Any]) -> tuple[Any, MutableMapping[str, Any]]:
        system_id = self._system_id()
        extra = dict(kwargs.get("extra") or {})
        extra["system_id"] = system_id
        kwargs["extra"] = extra
        return f"[sys {system_id if system_id is not None else '?'}] {msg}", kwargs


def system_logger(name: str, system_id: Callable[[], int | None]) -> SystemLogger:
    return SystemLogger(logging.getLogger(name), system_id)
