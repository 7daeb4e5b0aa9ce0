"""The shell around the pure core: MAVLink links, time, autopilot profiles, radar, trigger.

Every pymavlink import goes through ``ata_companion.link.codec``, which fixes MAVLink 2 before
pymavlink is first imported; ``translate`` is the only module that knows MAVLink's units and
frames (degE7, mm, cdeg, NED).
"""
