"""Keeping the autopilot's streams alive over a lossy link, on the autopilot's own clock.

ArduPilot sends nothing until asked (SET_MESSAGE_INTERVAL, one COMMAND_LONG per stream), and
a lossy link drops requests and ACKs alike: one lost request for SYSTEM_TIME leaves the agent
without GPS time while positions flow. ``StreamKeeper`` notes when each stream was last heard,
in the autopilot's boot milliseconds (so the rule holds at any simulator speed-up), and says
which to ask for again: those silent for three periods (at least ``MIN_SILENCE_MS``), each at
most once per ``MIN_SILENCE_MS``. Sans-I/O.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["StreamKeeper"]

MIN_SILENCE_MS = 2_000


class StreamKeeper:
    """Which of the wanted streams (message id -> rate in Hz) to ask for again."""

    def __init__(self, rates_hz: Mapping[int, float]) -> None:
        self.rates_hz = dict(rates_hz)
        self._heard_ms: dict[int, int] = {}
        self._asked_ms: dict[int, int] = {}

    def heard(self, msg_id: int, boot_ms: int) -> None:
        if msg_id in self.rates_hz:
            self._heard_ms[msg_id] = boot_ms

    def asked(self, msg_id: int, boot_ms: int) -> None:
        self._asked_ms[msg_id] = boot_ms

    def due(self, boot_ms: int) -> list[int]:
        """The streams to ask for now (and noted as asked)."""
        out = []
        for msg_id, rate_hz in self.rates_hz.items():
            silence_ms = max(MIN_SILENCE_MS, round(3000.0 / rate_hz))
            heard = self._heard_ms.get(msg_id)
            asked = self._asked_ms.get(msg_id)
            if heard is not None and boot_ms - heard <= silence_ms:
                continue
            if asked is not None and 0 <= boot_ms - asked < MIN_SILENCE_MS:
                continue
            self._asked_ms[msg_id] = boot_ms
            out.append(msg_id)
        return out

    def forget(self) -> None:
        """After an autopilot reboot: its streams are gone, and its clock restarted."""
        self._heard_ms.clear()
        self._asked_ms.clear()
