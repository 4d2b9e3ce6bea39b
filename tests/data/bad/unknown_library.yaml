backend: {type: scripted}
include: [fli]
tree: Inspect
