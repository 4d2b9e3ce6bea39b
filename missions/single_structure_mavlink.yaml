# Single structure over MAVLink: the same mission as single_structure.yaml, flown by the MAVLink
# backend against the loopback flight controller (PX4 rules, the PyBullet vehicle behind it), with the
# project's NMPC on the "companion" sending SET_ATTITUDE_TARGET. Protocol conformance, not a flight test.
#
#   terminal 1:  python -m flie_bt.vehicle_sim --world missions/worlds/single_structure.yaml
#   terminal 2:  flie-bt run missions/single_structure_mavlink.yaml --out runs/single_mavlink
#
# On a vehicle: drop sim_channel (the camera is then the RealSense) and set connection to the
# flight controller's port (e.g. /dev/ttyAMA0 or udpin:0.0.0.0:14540). docs/vehicle.md.
version: 1

backend:
  type: mavlink
  connection: udpout:127.0.0.1:14540     # the loopback FC listens on udpin:127.0.0.1:14540
  sim_channel: tcp:127.0.0.1:14600       # its camera frames and lock-step clock (loopback only)
  autopilot: px4
  control: attitude                      # NMPC here -> SET_ATTITUDE_TARGET; or position
  hover_thrust: 0.5
  tick_period: 0.05                      # s of backend time per tree tick (20 Hz)
  max_time: 1200.0
  seed: 0

# One safety section (docs/missions.md, docs/vehicle.md): the runner applies the fence and the controller
# watchdog per tick, the MAVLink backend the fence, heartbeat and camera rules at its control rate.
safety:
  geofence_min: [-4.0, -4.0, -0.5]       # m, world ENU: leaving this box (or a reference outside it) lands
  geofence_max: [6.0, 4.0, 3.0]
  controller_timeout: 2.0                # s of failed NMPC solves: hold, then land
  heartbeat_timeout: 1.5                 # s without a FC heartbeat: hold, then land
  camera_timeout: 1.0                    # s without a camera frame: hold, then land
  hold_time: 1.0                         # s of position hold before MAV_CMD_NAV_LAND

camera:                                  # the planner's alpha and beta (the D455's FOV)
  width: 848
  height: 480
  hfov_deg: 86.0
  vfov_deg: 57.0

parameters:                              # keep equal to single_structure.yaml's
  d_safety: 1.0
  gamma_h: 0.8
  gamma_v: 0.5
  hold_standoff: true
  top_margin_deg: 5.0

include: [flie]

tree:
  sequence:
    name: SingleStructure
    memory: false
    children:
      - GatherPose
      - GatherFrame
      - sequence:
          name: Mission
          memory: true
          children:
            - TakeOff: {altitude: 1.0}
            - FLIE
            - ReturnToBase: {name: ReturnHome, goal: home, along_trail: true}  # take-off point, along the flown path
            - Land
