# The examples of docs/missions.md in one mission (tests/test_trees_loader.py checks it validates).
version: 1
backend:
  type: scripted
  start_yaw: 3.14159
  boxes:
    - {center: [3.0, 0.0, 1.0], size: [1.0, 1.0, 2.0], texture: 3}
vehicle: {max_speed: 0.8}
camera: {width: 160, height: 100}
parameters: {d_safety: 1.0, gamma_h: 0.8}
include:
  - flie
  - lib/surveys.yaml
  - {file: lib/other.yaml, parameters: {d_safety: 1.5}, remap: {cloud: /uav2/cloud}}
subtrees:
  Survey:
    doc: inspect what is in view, then look around
    tree:
      sequence: [StructureInView, Inspect, ExploreE2]
tree:
  sequence:
    children:
      - Land
      - Inspect: {d_safety: 1.0}
      - Inspect:
          name: InspectNear
          d_safety: 0.8
          remap: {cloud: /uav2/cloud}
      - CheckBlackboardVariableValue: {name: TargetFound, variable: /flie/explore/target, operator: "!=", value: null}
      - TickCounter: {name: Hover, duration: 40}
      - sequence:
          name: Approach
          memory: true
          children: [StructureInView, {GoTo: {key: /flie/explore/target}}]
      - selector: [InspectionEngaged, ExploreE2]
      - parallel:
          policy: success_on_selected
          synchronise: true
          selected: [Land]
          children: [Land, {TickCounter: {name: Watchdog, duration: 1000}}]
      - timeout: {duration: 30.0, child: {GoTo: {position: [0, 0, 1.5]}}}
      - retry: {num_failures: 2, child: ExploreE2}
      - repeat: {num_success: -1, child: FlieRound}
      - one_shot: {policy: on_successful_completion, child: TakeOff}
      - failure_is_success: {child: ExploreE3}
      - eternal_guard:
          condition: {variable: /flie/engaged, operator: "==", value: true}
          child: Inspect
      - Survey
      - Survey: {name: CloseSurvey, d_safety: 0.8}
      - subtree: {id: Survey, gamma_h: 0.9}
      - subtree: Survey
      - Inspect: {remap: {cloud: /uav2/cloud, pose: /uav2/pose}}
      - FLIE: {remap: {pose: /uav2/pose}}
      - Survey2
      - Other
