backend: {type: scripted}
tree:
  Inspect:
    d_safety: 50.0
