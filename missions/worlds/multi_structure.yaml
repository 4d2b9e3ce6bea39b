# Two structures a few metres apart. "wall" is a broken wall: 6.0 m of 0.6 x 0.3 x 0.3 m bricks along +y
# at x = 2.0, 2.1 m high, with a 2.4 m breach (columns 3-6 missing) — wider than twice the standoff, so
# the inspection cannot see across it: at each side of the breach it stops (a convex edge), E1 sweeps
# the forward half-space and finds the wall's continuation on the other side, and the inspection
# re-engages there. "tower" stands 3.5 m behind the wall's breach; E3 (backtracking the wall's base loop
# looking outward) has to find it. The MAV starts facing away, in front of the wall's left section.
# Format: docs/worlds.md.
name: multi_structure
seed: 11
start:
  position: [0.0, -2.1]
  yaw_deg: 180
ground:
  size: [30, 30]
structures:
  - name: wall
    walls:
      - origin: [2.0, -3.0]
        yaw_deg: 90
        length: 6.0
        height: 2.1
        missing: [[3, 0], [3, 1], [3, 2], [3, 3], [3, 4], [3, 5], [3, 6],
                  [4, 0], [4, 1], [4, 2], [4, 3], [4, 4], [4, 5], [4, 6],
                  [5, 0], [5, 1], [5, 2], [5, 3], [5, 4], [5, 5], [5, 6],
                  [6, 0], [6, 1], [6, 2], [6, 3], [6, 4], [6, 5], [6, 6]]
  - name: tower
    towers:
      - center: [5.5, 0.0]
        footprint: [0.9, 0.6]
        height: 1.8
        block_height: 0.3
