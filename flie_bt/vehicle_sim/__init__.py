"""The loopback flight controller: the project's PyBullet vehicle behind MAVLink (protocol conformance,
not a flight test). ``python -m flie_bt.vehicle_sim --world WORLD --mavlink ADDRESS``; see docs/vehicle.md.

It imports the backends (the PyBullet vehicle, the MAVLink side channel); no backend imports it.
"""
