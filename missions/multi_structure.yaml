# Two structures (issue 4): a broken wall with a 2.4 m breach and a tower 3.5 m behind it. Take off, find
# the wall (E2), inspect it loop after loop at d_safety; at each side of the breach the inspection stops
# at the edge and E1 finds the continuation across it (re-engaging the same loop); at the wall's outer
# ends E1 finds nothing new and the inspection wraps around. After the last level: return to the wall's
# base pose, E3 looks outward along the base loop and finds the tower, which is inspected in turn; then
# E3 finds nothing more, the MAV returns and lands.
#
#   flie-bt run missions/multi_structure.yaml --out runs/multi
#
# Format: docs/missions.md. Behaviours and their parameters: docs/behaviours.md.
version: 1

backend:
  type: pybullet
  world: worlds/multi_structure.yaml    # relative to this file
  tick_period: 0.05                     # s of simulated time per tree tick (20 Hz)
  max_time: 1500.0                      # s: give up after this long (mission failed)
  seed: 0

camera:
  width: 848
  height: 480
  hfov_deg: 86.0
  vfov_deg: 57.0

parameters:
  d_safety: 1.0        # m, standoff
  gamma_h: 0.8
  gamma_v: 0.5
  hold_standoff: true  # next view pose at d_safety from the nearest point to it (edges, protrusions)
  edge_check: true     # Inspect stops at convex edges so that E1 can look across a gap
  exclude_level: true  # E1 ignores the face of the loop in progress: it looks for the continuation
  max_reengagements: 12
  max_gap: 2.8         # m: E1 bridges gaps up to this wide (and does not jump to the tower)

# The runner's safety rules (docs/missions.md): leaving the fence, or a reference outside it, stops the
# tree, holds and lands; so does a position controller failing for 2 s. The mission flies within
# x 0..7 m, y -4..4 m, z < 1.8 m; the fence leaves a margin of 4 m or more round that.
safety:
  geofence_min: [-4.0, -8.0, -0.5]   # m, world ENU: the ground and the take-off point are inside
  geofence_max: [11.0, 8.0, 3.5]
  controller_timeout: 2.0            # s

include: [flie]

tree:
  sequence:
    name: MultiStructure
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
