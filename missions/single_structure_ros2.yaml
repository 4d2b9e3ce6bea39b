# Single structure with the sensors over ROS 2: single_structure_mavlink.yaml with the camera
# (realsense2_camera topics) and the mocap pose (vrpn_mocap) taken from ROS 2, and the mission published
# on /flie/... for RViz2 or Foxglove. Protocol conformance, not a flight test (docs/vehicle.md, "ROS 2").
#
#   terminal 1:  python -m flie_bt.vehicle_sim --world missions/worlds/single_structure.yaml \
#                    --mavlink udpin:127.0.0.1:14540 --channel 127.0.0.1:14600 --ros2 --ros2-camera-rate 5
#   terminal 2:  flie-bt run missions/single_structure_ros2.yaml --out runs/single_ros2
#   terminal 3:  ros2 topic echo /flie/tree   (or rviz2 / Foxglove; the same ROS_DOMAIN_ID)
version: 1

backend:
  type: mavlink
  connection: udpout:127.0.0.1:14540     # the loopback FC listens on udpin:127.0.0.1:14540
  sim_channel: tcp:127.0.0.1:14600       # its camera frames and lock-step clock (loopback only)
  autopilot: px4
  control: attitude                      # NMPC here -> SET_ATTITUDE_TARGET; or position
  camera_source: ros2                    # depth + colour + CameraInfo from the RealSense topics
  pose_source: ros2                      # the mocap pose, forwarded to the FC as VISION_POSITION_ESTIMATE
  ros2:
    depth_topic: /camera/camera/aligned_depth_to_color/image_raw
    color_topic: /camera/camera/color/image_raw
    camera_info_topic: /camera/camera/color/camera_info
    pose_topic: /vrpn_mocap/flie/pose
    pose_type: pose
    world_frame: map
    camera_qos: reliable                 # the loopback waits for delivery in lock-step (docs/vehicle.md)
    publish: true                        # mission out on /flie/...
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
