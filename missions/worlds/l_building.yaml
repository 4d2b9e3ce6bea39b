# An L-shaped building of 0.6 x 1.2 x 0.3 m blocks, 1.5 m high: wing A runs along +x from x = 2.5 m
# (x 2.5..4.9, y -0.6..0.6), wing B stands on A's far end and runs along +y (x 3.7..4.9, y 0.6..2.4).
# The inspection loop, travelling left along A's near face and round its corner, follows A's +y face
# towards the inner corner at (3.7, 0.6): wing B stands across its path (issue 13). The MAV starts at the
# origin facing away, as in single_structure. Ground-truth volume (2.4 + 1.8) x 1.2 x 1.5 = 7.56 m³. Format: docs/worlds.md.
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
      - origin: [2.5, 0.0]       # wing A: centre line y = 0, from x = 2.5 along +x
        yaw_deg: 0
        length: 2.4
        height: 1.5
        block: [0.6, 1.2, 0.3]
      - origin: [4.3, 0.6]       # wing B: centre line x = 4.3, from y = 0.6 along +y
        yaw_deg: 90
        length: 1.8
        height: 1.5
        block: [0.6, 1.2, 0.3]
