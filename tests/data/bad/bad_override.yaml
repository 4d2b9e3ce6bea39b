backend: {type: scripted}
subtrees:
  Survey: {sequence: [Inspect, Land]}
tree:
  Survey: {d_safty: 1.5}
