# Single structure (the paper's indoor mock-up, section 5): take off, find the structure (E2), inspect it
# loop after loop at d_safety, return to base, look outward (E3), land.
#
#   flie-bt validate missions/single_structure.yaml
#   flie-bt tree missions/single_structure.yaml
#   flie-bt run missions/single_structure.yaml --out runs/single
#
# Format: docs/missions.md. Behaviours and their parameters: docs/behaviours.md, `flie-bt behaviours NAME`.
version: 1

backend:
  type: pybullet
  world: worlds/single_structure.yaml   # relative to this file
  tick_period: 0.05                     # s of simulated time per tree tick (20 Hz)
  max_time: 1200.0                      # s: give up after this long (mission failed)
  seed: 0

camera:                                 # the D455; its FOV is also the planner's alpha and beta
  width: 848
  height: 480
  hfov_deg: 86.0                        # alpha
  vfov_deg: 57.0                        # beta

# Mission-wide parameters: every behaviour that declares one of these names inherits it (unless the
# node or a subtree call sets its own). The paper's table 1.
parameters:
  d_safety: 1.0        # m, standoff
  gamma_h: 0.8
  gamma_v: 0.5
  hold_standoff: true  # next view pose at d_safety from the nearest point to it (edges, protrusions)
  top_margin_deg: 5.0  # keep climbing while P_c reaches within 5° of the view's top (the 1.5 m top from 1 m)

# The runner's safety rules (docs/missions.md): leaving the fence, or a reference outside it, stops the
# tree, holds and lands; so does a position controller failing for 2 s. The mission flies within
# x 0..5 m, y -1.7..1.9 m, z < 1.6 m; the fence leaves a margin of 3 m or more round that.
safety:
  geofence_min: [-4.0, -5.0, -0.5]   # m, world ENU: the ground and the take-off point are inside
  geofence_max: [9.0, 5.0, 3.5]
  controller_timeout: 2.0            # s

include: [flie]        # FLIE, FlieRound, Inspection, Exploration, FlieMission

tree:
  sequence:
    name: SingleStructure
    memory: false              # every tick: gather first, then decide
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
