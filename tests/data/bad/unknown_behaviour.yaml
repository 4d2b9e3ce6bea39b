backend: {type: scripted}
tree:
  sequence:
    children:
      - Inspect
      - ExplorE2
