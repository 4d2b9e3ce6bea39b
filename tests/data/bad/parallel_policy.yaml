backend: {type: scripted}
tree:
  parallel:
    policy: success_on_al
    children: [Inspect, Land]
