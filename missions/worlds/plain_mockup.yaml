# The paper's mock-up (worlds/single_structure.yaml) built of plain, untextured blocks: ORB finds ~80
# descriptors a frame instead of ~1500, so scene recognition's scores are noise. Issue 13 found the
# stock mission here climbing on a false revisit half-way round, ending the inspection and flying E3
# through the structure. Same geometry as the mock-up: ground-truth volume 2.106 m³. Format: docs/worlds.md.
name: plain_mockup
seed: 7
start:
  position: [0.0, 0.0]
  yaw_deg: 180
ground:
  size: [30, 30]
structures:
  - name: mockup
    texture: plain
    walls:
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
      - center: [3.1, 0.75, 0.75]   # the protrusion on the +y face
        size: [0.6, 0.3, 0.3]
    towers:
      - center: [3.85, -0.3]        # the free-standing pillar 0.3 m off the far face
        footprint: [0.3, 0.3]
        height: 1.2
        block_height: 0.3
