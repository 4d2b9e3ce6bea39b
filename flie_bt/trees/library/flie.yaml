# The FLIE subtrees: the paper's Algorithm 1 (inspection) and Algorithm 2 (exploration) as data.
#
# Use them with `include: [flie]`. Each tick must start by gathering data (GatherPose, GatherFrame) in a
# sequence *without* memory, before the decision subtree; `FlieMission` is that whole mission, `FLIE` the
# inspect-explore loop between take-off and landing:
#
#   tree:
#     sequence:
#       memory: false
#       children: [GatherPose, GatherFrame, {sequence: {children: [TakeOff, FLIE, ReturnToBase, Land]}}]
#
# Faults: GatherFrame drops empty/NaN/stale frames (the deciding behaviour holds and asks again) and, past
# its frame_timeout without a valid frame, holds, lands and fails the mission itself ('camera failed'),
# so no failure branch is needed here; the runner lands on the mission time limit (docs/faults.md).
#
# Every parameter of the behaviours inside can be overridden at the call (`- FLIE: {d_safety: 1.2}`) or
# mission-wide (`parameters: {d_safety: 1.2}`).
version: 1
subtrees:
  FLIE:
    doc: >-
      Round after round until exploration finds nothing more: then SUCCESS, so the caller lands.
      FAILURE only if a round fails for another reason than "nothing found" (cannot happen: see FlieRound).
    tree:
      failure_is_success:
        child:
          repeat:
            name: RoundAfterRound
            num_success: -1
            child: FlieRound

  FlieRound:
    doc: >-
      One round: inspect the structure in view (Algorithm 1), or search for one (Algorithm 2), then fly
      to what was found. SUCCESS after approaching a structure (the next round inspects it), or after
      an approach failed (refused, blocked: RejectTarget remembers the target and the next round explores
      again, choosing another); FAILURE when nothing was found (E3 found nothing after a finished
      inspection, or E1/E2/E3 all found nothing) or RejectTarget gave up.
    tree:
      sequence:
        memory: true
        children:
          - selector:
              name: InspectOrSearch
              memory: true
              children:
                - Inspection
                - Exploration
          - CheckBlackboardVariableValue:
              name: TargetFound
              variable: /flie/explore/target
              operator: "!="
              value: null
          - selector:
              name: ApproachOrReject
              memory: true
              children:
                - GoTo:
                    name: Approach
                    key: /flie/explore/target
                - RejectTarget

  Inspection:
    doc: >-
      Algorithm 1. Inspect the structure in view at d_safety, loop after loop (SceneRecog raises
      visited_scene on a revisit, Inspect then climbs a level), until nothing of it is above the next
      view pose; look back at what the loops saw and never had in P_c (LookBack: the inner faces of a
      pocket between the members of a cluster, whose mouth the loop passed); return to base, then
      backtrack with E3 looking outward for the next structure.
      A return to base the safety layer refuses (the base pose is too near something seen since) does
      not skip E3, which reaches its first view along the flown path from wherever the vehicle is:
      skipped, the next round's E2 started a new inspection and the structure's loop, with what lay
      beyond it, was never backtracked (held-out gen907 missed its third structure that way).
      SUCCESS once inspected (whether E3 found a target or not: FlieRound checks);
      FAILURE when no structure is in view or it was lost mid-inspection (Exploration takes over).
    tree:
      sequence:
        memory: true
        children:
          - StructureInView
          - sequence:
              name: InspectionStep
              memory: false
              children:
                - SceneRecog
                - Inspect
          - failure_is_success:
              name: LookBackIfAny
              child: LookBack
          - failure_is_success:
              name: ReturnToBaseIfClear
              child: ReturnToBase
          - failure_is_success:
              name: BacktrackE3
              child:
                ExploreE3: {name: ExploreE3AfterInspection}

  Exploration:
    doc: >-
      Algorithm 2. E1 when an inspection was engaged (surface discontinuity), else E2 (full turn), else
      E3 (backtrack the base loop looking outward). SUCCESS with /flie/explore/target set; FAILURE when G
      = 0 everywhere: the mission ends.
    tree:
      selector:
        memory: true
        children:
          - sequence:
              name: E1
              memory: true
              children:
                - InspectionEngaged
                - ExploreE1
          - ExploreE2
          - ExploreE3

  FlieMission:
    doc: >-
      A whole mission: gather pose and frame at the front of every tick, take off, FLIE, return to base
      and land. SUCCESS once landed (outcome 'complete').
    tree:
      sequence:
        memory: false
        children:
          - GatherPose
          - GatherFrame
          - sequence:
              name: Mission
              memory: true
              children:
                - TakeOff
                - FLIE
                - ReturnToBase: {name: ReturnHome, goal: home, along_trail: true}
                - Land
