backend:
  type: pybulet
tree: Inspect
