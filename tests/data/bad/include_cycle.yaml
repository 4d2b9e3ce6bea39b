backend: {type: scripted}
include: [include_cycle_b.yaml]
tree: Inspect
