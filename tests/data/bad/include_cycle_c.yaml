include: [include_cycle_b.yaml]
subtrees:
  C: Land
