backend: {type: scripted}
tree:
  no_such_module_xyz:Thing: {}
