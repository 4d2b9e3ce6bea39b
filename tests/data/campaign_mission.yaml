# The CI campaign's mission (tests/test_campaign_executors.py): take off, one E2 turn, land. Short and
# cheap (a 424 x 240 camera), but the whole machinery: PyBullet, the NMPC, the camera, a run directory.
version: 1
backend:
  type: pybullet
  world: ../../missions/worlds/single_structure.yaml   # a campaign replaces it with each of its worlds
  tick_period: 0.05
  max_time: 60.0
camera:
  width: 424
  height: 240
  hfov_deg: 86.0
  vfov_deg: 57.0
safety:
  geofence_min: [-4.0, -5.0, -0.5]
  geofence_max: [9.0, 5.0, 3.5]
tree:
  sequence:
    name: LookAround
    memory: false
    children:
      - GatherPose
      - GatherFrame
      - sequence:
          name: Mission
          memory: true
          children:
            - TakeOff: {altitude: 1.0}
            - ExploreE2
            - Land
