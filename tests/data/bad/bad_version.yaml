version: 2
backend: {type: scripted}
tree: Inspect
