backend:
  type: scripted
  tick_perod: 0.1
tree: Inspect
