backend: {type: scripted}
tree:
  sequence:
    children:
      - GoTo: {yaw: 0.0}
