backend: {type: scripted}
subtrees:
  Survey: {sequence: [Inspect]}
tree:
  subtree: {id: Survy}
