"""Low-level control: the NMPC that turns position+yaw references into [roll, pitch, yaw-rate, thrust]."""
