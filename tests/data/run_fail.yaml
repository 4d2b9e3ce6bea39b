# Takes off, then a step fails: the mission failed (exit 1); the Land node is never reached.
version: 1
backend: {type: scripted, tick_period: 0.1}
tree:
  sequence:
    name: Mission
    children:
      - toy_behaviours:Climb: {name: TakeOff, altitude: 0.5}
      - Failure: {name: Broken}
      - toy_behaviours:Descend: {name: Land}
