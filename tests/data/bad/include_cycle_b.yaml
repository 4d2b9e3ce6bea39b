include: [include_cycle_c.yaml]
subtrees:
  B: Inspect
