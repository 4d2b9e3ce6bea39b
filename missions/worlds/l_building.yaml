# An L-shaped building of 0.6 x 1.2 x 0.3 m blocks, 1.5 m high (issue 13: the stock loop flew along the
# first wing's face into the second). Wing A runs along +x from x = 2.5 m (x 2.5..4.3, y -0.6..0.6);
# wing B stands on A's far end and runs along +y (x 3.1..4.3, y 0.6..2.4). The inspection loop starts on
# A's near face (x = 2.5), travels left round A's corner and along A's +y face, 0.6 m long, into the inner
# corner at (3.1, 0.6): wing B's face stands across its path, to the side of a camera that looks at A.
# The MAV starts at the origin facing away, as in single_structure. Ground-truth volume
# (1.8 + 1.8) x 1.2 x 1.5 = 6.48 m³. Format: docs/worlds.md.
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
        length: 1.8
        height: 1.5
        block: [0.6, 1.2, 0.3]
      - origin: [3.7, 0.6]       # wing B: centre line x = 3.7, from y = 0.6 along +y
        yaw_deg: 90
        length: 1.8
        height: 1.5
        block: [0.6, 1.2, 0.3]
