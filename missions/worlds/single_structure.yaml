# The paper's mock-up, in simulation: one discontinuous EverBlock-like structure (a 1.2 x 1.2 x 1.5 m
# body of 0.6 x 0.6 x 0.3 m blocks with two blocks missing, a protruding brick on its +y face, and a
# free-standing pillar 0.3 m behind it). Ground-truth volume 2.106 m³ (the paper measured 2.13 m³).
# The MAV starts at the origin facing -x, away from the structure (its near face is at x = 2.2 m), so
# exploration (E2) has to find it. Format: docs/worlds.md.
name: single_structure
seed: 7
start:
  position: [0.0, 0.0]
  yaw_deg: 180
ground:
  size: [30, 30]
structures:
  - name: mockup
    walls:
      # Two side-by-side rows of 0.6 m cubes-by-half (0.6 x 0.6 x 0.3), 2 columns x 5 rows each.
      - origin: [2.2, -0.3]
        yaw_deg: 0
        length: 1.2
        height: 1.5
        block: [0.6, 0.6, 0.3]
        missing: [[1, 4]]          # the far top corner
      - origin: [2.2, 0.3]
        yaw_deg: 0
        length: 1.2
        height: 1.5
        block: [0.6, 0.6, 0.3]
        missing: [[0, 2]]          # a notch at mid-height on the near corner
    blocks:
      - center: [3.1, 0.75, 0.75]   # the protrusion: a brick sticking 0.3 m out of the +y face
        size: [0.6, 0.3, 0.3]
    towers:
      - center: [3.85, -0.3]        # discontinuity: a pillar standing 0.3 m off the far face
        footprint: [0.3, 0.3]
        height: 1.2
        block_height: 0.3
