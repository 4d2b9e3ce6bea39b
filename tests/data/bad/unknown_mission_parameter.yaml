backend: {type: scripted}
parameters:
  d_safety: 1.0
  gama_h: 0.7
tree: Inspect
