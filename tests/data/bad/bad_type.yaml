backend: {type: scripted}
tree:
  Inspect: {d_safety: far}
