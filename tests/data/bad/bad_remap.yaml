backend: {type: scripted}
tree:
  Inspect:
    remap: {clouds: /uav2/cloud}
