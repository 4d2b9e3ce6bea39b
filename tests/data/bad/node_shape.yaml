backend: {type: scripted}
tree:
  sequence:
    children:
      - Inspect:
        d_safety: 1.0
