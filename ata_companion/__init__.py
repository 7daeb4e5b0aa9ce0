"""ata-companion: almost communication-less task allocation for PX4/ArduPilot fleets."""

__version__ = "0.1.0"
