subtrees:
  Other: Inspect
