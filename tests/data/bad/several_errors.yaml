backend: {type: scripted}
tree:
  sequence:
    children:
      - Inspect: {d_safty: 1.0}
      - ExplorE2
      - Land: {final: maybe}
