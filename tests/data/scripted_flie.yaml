# A whole FLIE mission on the scripted backend (one box), ~2 s: the run-record and report tests fly it.
version: 1
backend:
  type: scripted
  tick_period: 0.05
  max_time: 300.0
  start_position: [0.5, 0.0, 0.0]
  boxes:
    - {center: [2.0, 0.0, 0.8], size: [1.0, 1.0, 1.6]}
camera: {width: 160, height: 100}
parameters: {d_safety: 1.0}
include: [flie]
tree: FlieMission
