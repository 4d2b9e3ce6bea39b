"""The MAVLink real-vehicle backend (PX4 / ArduPilot flight controllers)."""
