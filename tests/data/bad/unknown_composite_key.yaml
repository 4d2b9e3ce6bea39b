backend: {type: scripted}
tree:
  sequence:
    memry: true
    children: [Inspect]
