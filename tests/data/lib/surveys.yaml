subtrees:
  Survey2: {sequence: [StructureInView, Inspect, ExploreE2]}
