# A complete mission on the scripted backend with the test behaviours: take off, hover, land.
version: 1
backend:
  type: scripted
  tick_period: 0.1
  boxes:
    - {center: [3.0, 0.0, 1.0], size: [1.0, 1.0, 2.0]}
tree:
  sequence:
    name: Mission
    children:
      - toy_behaviours:Climb: {name: TakeOff, altitude: 1.0}
      - timeout: {duration: 5.0, child: {TickCounter: {name: Hover, duration: 5}}}
      - toy_behaviours:Descend: {name: Land}
