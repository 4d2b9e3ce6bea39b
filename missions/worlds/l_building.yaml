# An L-shaped building, one 0.6 m block thick and 1.5 m high (issue 13: new structures in the world format
# broke the stock mission at concave corners). Wing A runs along +x (x 2.2..5.2, y -0.3..0.3); wing B
# stands on A's near end and runs along +y (x 2.2..2.8, y 0.3..2.1). The MAV starts at the origin facing
# away, as in single_structure; the loop starts on B's near face (x = 2.2), goes round B's far end and
# back along B's inner face into the inner corner at (2.8, 0.3), where wing A's face stands across its
# path, beside a camera that looks at B. Without the seen-space layer the stock mission passes 0.35 m
# from wing A there. Ground-truth volume (3.0 + 1.8) x 0.6 x 1.5 = 4.32 m³. Format: docs/worlds.md.
name: l_building
seed: 11
start:
  position: [0.0, 0.0]
  yaw_deg: 180
ground:
  size: [30, 30]
structures:
  - name: l_building
    walls:
      - origin: [2.2, 0.0]       # wing A: centre line y = 0, from x = 2.2 along +x
        yaw_deg: 0
        length: 3.0
        height: 1.5
        block: [0.6, 0.6, 0.3]
      - origin: [2.5, 0.3]       # wing B: centre line x = 2.5, from y = 0.3 along +y
        yaw_deg: 90
        length: 1.8
        height: 1.5
        block: [0.6, 0.6, 0.3]
