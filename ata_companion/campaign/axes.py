"""The campaign's grid: fleet sizes, seeds, fault axes and noise settings from the command line.

A fault *axis* is one world the campaign sweeps: ``none`` (clean) or profiles of
``sitl.faults`` joined by ``+`` (``sensors+wind``: both at once). ``--faults`` lists axes
separated by commas, so ``none,sensors,sensors+wind`` is three worlds, not one. Noise (the
mission's own ``simulation.sensor_noise``) stays a separate switch: it is the mission's model
of its sensors, while a profile replaces the figures it names.
"""

from __future__ import annotations

from dataclasses import dataclass

from ata_companion.errors import ConfigError
from sitl.faults import Faults, parse_faults

CLEAN = "none"
"""The axis with no fault profile."""

NOISE_MODES = {"off": (False,), "on": (True,), "both": (False, True)}
"""``--noise``: which of the mission's sensor-noise settings the campaign flies."""


@dataclass(frozen=True, slots=True)
class Axis:
    """One fault axis: its canonical name (``sensors+wind``) and the faults it stands for."""

    name: str
    faults: Faults


def parse_axes(text: str) -> list[Axis]:
    """``"none,sensors,sensors+wind"`` -> three axes; ``ConfigError("--faults", ...)`` on a mistake.

    Link profiles are refused here, before any run starts: the lockstep harness has no links
    (``all`` is allowed: there it means sensors + wind + clock, as in ``lockstep.simulate``).
    """
    axes: list[Axis] = []
    for raw in text.split(","):
        parts = [part.strip() for part in raw.split("+")]
        if not all(parts):
            raise ConfigError("--faults", "empty fault axis (axes are separated by ',', profiles within one by '+')", text)
        if CLEAN in parts and len(parts) > 1:
            raise ConfigError("--faults", f"'{CLEAN}' stands alone: it means no fault profile", raw.strip())
        name = "+".join(parts)
        try:
            faults = parse_faults(",".join(parts))
        except ValueError as exc:
            raise ConfigError("--faults", str(exc)) from None
        if faults.any_link and "all" not in faults.names:
            raise ConfigError("--faults", "link faults exist only on the MAVLink path (--sitl, ata-sitl), not in a campaign", name)
        if any(axis.name == name for axis in axes):
            raise ConfigError("--faults", "fault axis listed twice", name)
        axes.append(Axis(name, faults))
    return axes


def parse_numbers(text: str, option: str, *, low: int = 1, high: int | None = None,
                  max_count: int | None = None) -> list[int]:
    """``"1-20"`` or ``"6,8,16"`` (or both mixed) -> whole numbers in ``low..high``, in the given order.

    Each range is checked by its ends before it is expanded, so ``1-100000000`` is refused at
    once (``max_count``: most numbers the whole list may hold, repeats counted) instead of
    growing a list until memory runs out.
    """
    values: dict[int, None] = {}  # ordered, each number once
    counted = 0
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                first, last = (int(v) for v in part.split("-", 1))
            elif part:
                first = last = int(part)
            else:
                continue
            if min(first, last) < low:
                raise ConfigError(option, f"{min(first, last)} is below {low}: expected whole numbers >= {low}", text)
            if high is not None and max(first, last) > high:
                raise ConfigError(option, f"{max(first, last)} is above {high}: expected whole numbers up to {high}", text)
            if first > last:
                raise ConfigError(option, f"the range {part} is reversed: write it {last}-{first}", text)
            counted += last - first + 1
            if max_count is not None and counted > max_count:
                raise ConfigError(option, f"more than {max_count} numbers", text)
            values.update(dict.fromkeys(range(first, last + 1)))
    except ValueError:
        raise ConfigError(option, "expected numbers like 1-20 or 6,8,16", text) from None
    if not values:
        raise ConfigError(option, "expected at least one number, like 1-20 or 6,8,16", text)
    return list(values)
