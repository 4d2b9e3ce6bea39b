backend: {type: scripted}
tree:
  timeout:
    duration: -1
    child: Inspect
