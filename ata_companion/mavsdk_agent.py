"""``ata-companion run --backend mavsdk``: the same agent, its autopilot link carried by MAVSDK 4.

MAVSDK owns the connection; ``ata_companion.link.mavsdk_backend.MavsdkTransport`` makes it
look like any other transport, so the agent inside is the very same code.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from ata_companion.agent import Agent, AgentResult
from ata_companion.errors import ConfigError, LinkError
from ata_companion.link.mavsdk_backend import MavsdkTransport, mavsdk_url

__all__ = ["MavsdkAgent"]

LOG = logging.getLogger("ata_companion.mavsdk")


class MavsdkAgent:
    """``Agent`` with its autopilot link carried by MAVSDK; same ``run()``/``stop()``."""

    def __init__(self, mission: Any, url: str, radar: Any, *, config: Any, events: Any,
                 signing_key: bytes | None = None) -> None:
        if signing_key is not None:
            raise ConfigError("--signing-key", "cannot be checked with --backend mavsdk (MAVSDK does not expose frames)")
        self._mission, self._url, self._radar = mission, url, radar
        self._config, self._events = config, events
        self._agent: Any = None
        self._stopped = False

    def stop(self) -> None:
        self._stopped = True
        if self._agent is not None:
            self._agent.stop()

    async def run(self) -> Any:
        try:
            from mavsdk.asyncio import Configuration, Mavsdk
            from mavsdk.component_type import ComponentType
        except ImportError:
            raise ConfigError("--backend", "mavsdk needs the mavsdk package (pip install mavsdk)", "mavsdk") from None
        url = mavsdk_url(self._url)
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)) as sdk:
            try:
                await sdk.add_any_connection(url)
            except Exception as exc:
                raise LinkError(f"MAVSDK cannot open {url}: {exc}") from None
            system = None
            while system is None and not self._stopped:
                system = await sdk.first_autopilot(timeout_s=1.0)
            if system is None:
                return AgentResult("stopped", reason="stopped before an autopilot was heard")
            transport = MavsdkTransport(system)
            watcher = asyncio.ensure_future(_watch_systems(sdk, system, transport))
            watcher.add_done_callback(_watcher_done)
            self._agent = Agent(self._mission, transport, self._radar, config=self._config, events=self._events)
            if self._stopped:
                self._agent.stop()
            try:
                return await self._agent.run()
            finally:
                watcher.cancel()


def _watcher_done(task: asyncio.Future[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        LOG.error("MAVSDK system watch failed: %s; triggers from systems not yet heard will not be", task.exception())


async def _watch_systems(sdk: Any, autopilot: Any, transport: MavsdkTransport) -> None:
    autopilot_id = await autopilot.get_system_id()
    seen = {autopilot_id}
    while True:
        for other in await sdk.get_systems():
            system_id = await other.get_system_id()
            if system_id not in seen:
                seen.add(system_id)
                transport.listen_for_broadcasts(other)
        await asyncio.sleep(0.2)
