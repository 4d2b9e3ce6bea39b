backend: {type: scripted}
tree:
  Inspect:
    d_safety: 1.0
    d_safety: 2.0
