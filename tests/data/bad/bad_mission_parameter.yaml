backend: {type: scripted}
parameters:
  d_safety: -1.0
tree:
  sequence: [Inspect, ExploreE2]
