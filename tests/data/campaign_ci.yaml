# A 6-run campaign for CI: one short mission on three generated worlds, without and with a fault.
version: 1
name: ci
missions: [campaign_mission.yaml]
worlds:
  - generate: {seeds: [1, 2, 3], structures: 1}
seeds: [0]
faults:
  none: {}
  dropout: {depth_dropout: {fraction: 0.05}}
max_time: 60
