# A low body: 2.4 x 1.2 x 1.2 m of textured blocks, turned 35° and standing off to one side of the start
# (its centre 3.3 m away, 33° to the left of straight behind). Lower than the flight altitude plus half
# the view: from the 1.0 m take-off altitude the 57° view reaches down only to ~0.46 m at the 1 m
# standoff, so the foot of its long faces, seen square-on, is out of view unless the inspection goes
# down to it (issue 13's body: side coverage 0.73; this one, flown from 1.0 m, 0.973: the approach and
# the corners saw the rest). Ground-truth volume 3.456 m³. Format: docs/worlds.md.
name: low_structure
seed: 5
start:
  position: [0.0, 0.0]
  yaw_deg: 180
ground:
  size: [30, 30]
structures:
  - name: low_body
    towers:
      - center: [2.8, 1.8]
        footprint: [2.4, 1.2]
        height: 1.2
        block_height: 0.3
        yaw_deg: 35
