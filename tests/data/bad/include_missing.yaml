backend: {type: scripted}
include:
  - flie
  - lib/not_there.yaml
tree: Inspect
