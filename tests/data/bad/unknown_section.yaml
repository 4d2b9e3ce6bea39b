backend: {type: scripted}
paramters: {d_safety: 1.0}
tree: Inspect
