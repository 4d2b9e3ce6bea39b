"""The loopback flight controller: the project's PyBullet vehicle behind MAVLink (protocol conformance,
not a flight test). ``python -m flie_bt.vehicle_sim --world WORLD --mavlink ADDRESS``; see docs/vehicle.md.

Kept free of PyBullet imports so that the backend can use :mod:`.channel` alone.
"""
