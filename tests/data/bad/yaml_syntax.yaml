backend: {type: scripted}
tree:
  sequence:
    children: [Inspect, Land
