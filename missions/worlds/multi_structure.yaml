# Two structures a few metres apart. "wall" is a 4.2 m long, 1.2 m high wall of 0.6 x 0.3 x 0.3 m
# bricks along +y at x = 2.0 with a 1.8 m gap (columns 2-4 missing), so inspection loses the structure at
# the gap and E1 has to re-engage it on the other side. "tower" stands 3.5 m behind the wall; E3 (looking
# away from the inspected wall) or E2 has to find it. Format: docs/worlds.md.
name: multi_structure
seed: 11
start:
  position: [0.0, 0.0]
  yaw_deg: 180
structures:
  - name: wall
    walls:
      - origin: [2.0, -2.1]
        yaw_deg: 90
        length: 4.2
        height: 1.2
        missing: [[2, 0], [2, 1], [2, 2], [2, 3],
                  [3, 0], [3, 1], [3, 2], [3, 3],
                  [4, 0], [4, 1], [4, 2], [4, 3]]
  - name: tower
    towers:
      - center: [5.5, 2.5]
        footprint: [0.9, 0.6]
        height: 1.5
        block_height: 0.3
