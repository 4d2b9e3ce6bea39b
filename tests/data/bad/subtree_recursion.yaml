backend: {type: scripted}
subtrees:
  Outer: {sequence: [Inspect, Inner]}
  Inner: {selector: [Outer, Land]}
tree: Outer
