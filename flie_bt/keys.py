"""Every blackboard key the FLIE behaviours share, in one place.

A bottom module of its own: the behaviours write these keys and the runner, the recorder, the live view
and the ROS 2 mission output read them, none of them by importing a behaviour.

All keys live under ``/flie/``. A behaviour registers the keys it uses (with read or write access) in
its constructor; a mission can remap any of them (``remappings={"/flie/pose": "/uav2/pose"}``, or the
short form ``{"pose": "/uav2/pose"}``), e.g. to run two vehicles in one tree.

The table :data:`KEYS` documents each key: the value's type and meaning. Writers are listed so that a
reader knows where a value comes from; readers are listed in each behaviour's docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

NAMESPACE = "/flie"


@dataclass(frozen=True)
class Key:
    """A documented blackboard key."""

    name: str  # absolute, e.g. "/flie/pose"
    type: str  # the value's Python type, for the docs
    doc: str
    writers: str = ""

    @property
    def short(self) -> str:
        """The name relative to ``/flie/`` (used as the short form in remappings)."""
        return self.name[len(NAMESPACE) + 1 :] if self.name.startswith(NAMESPACE + "/") else self.name


def _k(short: str, type_: str, doc: str, writers: str = "") -> Key:
    return Key(f"{NAMESPACE}/{short}", type_, doc, writers)


# --- sensing ------------------------------------------------------------------------------------------
POSE = _k(
    "pose",
    "VehicleState",
    "ξ: latest vehicle state (position (3,) m world ENU, yaw rad, stamp s, velocity, flight_state).",
    "GatherPose (every tick)",
)
TRAIL = _k(
    "trail",
    "np.ndarray (N,3)",
    "The flown path: a position every `trail_spacing` m while taking off or flying (world, m). Space "
    "the vehicle has flown through is free: routes back (ReturnToBase `along_trail`, E3) follow it.",
    "GatherPose",
)
FRAME_REQUEST = _k(
    "frame/request",
    "bool",
    "Set True by a decision behaviour that wants a new capture; GatherFrame captures on the next tick "
    "and clears it (rendering costs ~80 ms in simulation, so frames are taken only on request).",
    "Inspect, ExploreE1/E2/E3, StructureInView (set); GatherFrame (clear)",
)
FRAME_SEQ = _k(
    "frame/seq",
    "int",
    "Number of frames gathered so far (0 before the first); a behaviour waits for it to grow past the "
    "value it saw when requesting.",
    "GatherFrame",
)
FRAME_STAMP = _k("frame/stamp", "float", "Backend time (s) of the latest gathered frame.", "GatherFrame")
FRAME = _k(
    "frame/raw",
    "SensorFrame | None",
    "The latest raw frame (depth, RGB, intrinsics, T_world_optical), for behaviours that filter "
    "differently (exploration's longer range) and for scene recognition's RGB image (`frame.rgb`: a "
    "simulated frame renders it on this first read; `frame.has_rgb` asks without rendering).",
    "GatherFrame",
)
CAPTURE_POSE = _k(
    "frame/pose", "VehicleState", "Vehicle state at the capture of the latest frame.", "GatherFrame"
)
CLOUD = _k(
    "cloud",
    "np.ndarray (M,3)",
    "P_c: the latest frame filtered (range, lateral, ground mask, voxel grid), world frame, metres.",
    "GatherFrame",
)
SURFACES = _k(
    "surfaces",
    "SurfaceLedger",
    "Every frame's surfaces out to GatherFrame's seen_range, and those in P_c (flie_bt.perception."
    "surfaces): LookBack flies to what a finished inspection saw but never inspected. No view of the "
    "loop is taken from it.",
    "GatherFrame",
)

# --- inspection ---------------------------------------------------------------------------------------
POI = _k(
    "poi", "np.ndarray (3,) | None", "p_poi: nearest point of P_c to the MAV at the last step.", "Inspect"
)
VISITED_SCENE = _k(
    "visited_scene",
    "bool",
    "True when scene recognition fired a revisit on the latest frame: the next view pose climbs a level.",
    "SceneRecog",
)
SCENE = _k(
    "scene/result",
    "SceneResult | None",
    "Latest scene-recognition result (similarity, threshold, revisit...), for telemetry.",
    "SceneRecog",
)
SCENE_NEW_LOOP = _k(
    "scene/new_loop",
    "bool",
    "Request for SceneRecog to take a new query image I_q from the next frame (a new structure starts).",
    "Inspect (set), SceneRecog (clear)",
)
SCENE_SEQ = _k("scene/seq", "int", "frame/seq of the last frame SceneRecog processed.", "SceneRecog")
ENGAGED = _k(
    "engaged",
    "bool",
    "An inspection is in progress and not finished (set by Inspect's first step; cleared when the "
    "inspection finishes or when E1 cannot re-engage). Selects E1 after the structure is lost.",
    "Inspect, ExploreE1",
)
INSPECTION_POSES = _k(
    "inspection/poses",
    "list[ViewPose]",
    "ξ_insp: the capture poses of the base (first) inspection loop of the current structure, as flown, "
    "in order; E3 backtracks through them and empties the list (what it did not get to: "
    "`/flie/explore/backtrack`).",
    "Inspect (append), ExploreE3 (clear)",
)
INSPECTION_LEVEL = _k(
    "inspection/level", "int", "Inspection loop index of the current structure (0 = base loop).", "Inspect"
)
INSPECTION_LOOP = _k(
    "inspection/loop",
    "LevelState",
    "What the frames of the loop in progress saw of the structure (highest point, whether it reached "
    "the top of a view, steps): the end test is judged on it when the loop is complete.",
    "Inspect",
)
INSPECTION_POIS = _k(
    "inspection/pois",
    "list[np.ndarray (3,)]",
    "Points of interest of the current structure (all levels).",
    "Inspect",
)
INSPECTION_LEVEL_POIS = _k(
    "inspection/level_pois",
    "list[np.ndarray (3,)]",
    "Points of interest of the current loop (level) only; ExploreE1 with `exclude_level` ignores the "
    "surface around them, so its sweep finds the continuation rather than the face just inspected.",
    "Inspect",
)
INSPECTION_LEVEL_VIEWS = _k(
    "inspection/level_views",
    "list[np.ndarray (3,)]",
    "Where each of the current loop's POIs was seen from (capture positions, in the same order): the "
    "side of the face each POI is on, for ExploreE1's `exclude_level`.",
    "Inspect",
)
INSPECTION_LEVEL_CUT = _k(
    "inspection/level_cut",
    "list[int]",
    "Indices into `/flie/inspection/pois` of the current loop's POIs whose frame reached the top of the "
    "view (the structure may continue above them): the next loop should go round them.",
    "Inspect",
)
INSPECTION_BELOW_CUT = _k(
    "inspection/below_cut",
    "list[int]",
    "The loop below's `level_cut`, waiting for the current loop to be complete: those of them it did not "
    "go round (seen from above) join `/flie/inspection/open`.",
    "Inspect",
)
INSPECTION_OPEN = _k(
    "inspection/open",
    "list[int]",
    "Indices into `/flie/inspection/pois` of POIs seen cut off by the top of the view that no higher loop "
    "went round (a taller part beside the structure, passed with the camera on the structure): left out "
    "of `/flie/inspected/pois` when the inspection finishes, for exploration to find.",
    "Inspect",
)
OPEN_PARTS = _k(
    "inspection/open_parts",
    "ndarray (N, 3)",
    "The POIs a finished inspection left open (`/flie/inspection/open`): the next E3 looks back at them "
    "from the base loop before it looks outward, and forgets them.",
    "Inspect (set), ExploreE3 (clear)",
)
INSPECTION_REFUSED = _k(
    "inspection/refused",
    "list[ViewPose]",
    "Capture poses of the current level where the safety layer refused the next view pose: refused "
    "again within d_safety of one (exploration led back to it), Inspect moves the pose clear of the "
    "obstacle (`clear_margin`).",
    "Inspect",
)
INSPECTION_STEPS = _k(
    "inspection/steps",
    "int",
    "View poses Inspect has flown in the whole mission (never reset): how far the inspection got since an "
    "exploration target was chosen.",
    "Inspect",
)
INSPECTION_EDGE = _k(
    "inspection/edge",
    "ViewPose | None",
    "Set when Inspect stopped at a convex edge (`edge_check`) to let E1 look for a continuation: the "
    "capture pose to resume the inspection from (wrapping around the edge) if E1 finds none.",
    "Inspect (set), ExploreE1 (clear)",
)
INSPECTION_DEAD_END = _k(
    "inspection/dead_end",
    "ViewPose | None",
    "Set by E1 when it found no continuation beyond the edge Inspect stopped at and sent the vehicle back "
    "to it: Inspect, resuming there, remembers the edge as a dead end and does not stop at it again.",
    "ExploreE1 (set), Inspect (clear)",
)
INSPECTED_POIS = _k(
    "inspected/pois",
    "np.ndarray (K,3)",
    "POIs of every *finished* structure: exploration and inspection ignore cloud points within "
    "`exclude_radius` (horizontal distance) of them, so the MAV does not re-inspect a structure.",
    "Inspect (on finish)",
)
STRUCTURES = _k("inspected/count", "int", "Number of structures whose inspection finished.", "Inspect")
BASE_POSE = _k(
    "base_pose",
    "ViewPose | None",
    "First view pose of the current structure's base loop (ReturnToBase's target).",
    "Inspect",
)
HOME = _k("home", "ViewPose | None", "Where the vehicle took off (fallback for ReturnToBase).", "TakeOff")

# --- exploration --------------------------------------------------------------------------------------
GAINS = _k(
    "explore/gains",
    "list[tuple[float, int]]",
    "(heading rad, G) of each view of the latest exploration phase, in the order flown.",
    "ExploreE1, ExploreE2, ExploreE3",
)
TARGET = _k(
    "explore/target",
    "ViewPose | None",
    "Approach pose found by exploration: d_safety (horizontally) short of the nearest point of the best "
    "view's cloud, facing it. GoTo(key='/flie/explore/target') flies there.",
    "ExploreE1, ExploreE2, ExploreE3",
)
REJECTED = _k(
    "explore/rejected",
    "list[ViewPose]",
    "Exploration targets whose approach failed (refused by the safety layer, blocked, not reached) or led "
    "nowhere (the inspection that followed flew `fruitless_steps` view poses at most, or the same target "
    "came up again): exploration does not choose a view whose target is within d_safety of one of them, "
    "facing within half the view of it.",
    "RejectTarget, ExploreE1/E2/E3",
)
BACKTRACK = _k(
    "explore/backtrack",
    "list[ViewPose]",
    "Base-loop poses an earlier E3 did not get to (it stopped at a target, in base-loop order): the next "
    "E3 backtracks them after ξ_insp (backtrack_spacing apart), so neither a target that led nowhere "
    "(the inspection it started replaced ξ_insp) nor one that led to the next structure ends the search "
    "along the earlier loop.",
    "ExploreE3",
)
LAST_CHOICE = _k(
    "explore/last_choice",
    "tuple[ViewPose, int, int] | None",
    "The target chosen last by any policy, `/flie/inspection/steps` then, and how many times it had come "
    "up among `/flie/explore/recent_choices`; kept when the target is cleared. The next exploration finds "
    "from it whether the approach led to an inspection.",
    "ExploreE1, ExploreE2, ExploreE3",
)
RECENT_CHOICES = _k(
    "explore/recent_choices",
    "list[ViewPose]",
    "The last repeat_window targets chosen by any policy: a target that comes up among them more than "
    "max_repeats times (same spot, same heading) is rejected, even when other choices came in between.",
    "ExploreE1, ExploreE2, ExploreE3",
)
PHASE = _k("explore/phase", "str", "Last exploration policy run ('E1', 'E2', 'E3').", "ExploreE1/E2/E3")

# --- mission ------------------------------------------------------------------------------------------
REFERENCE = _k("reference", "Reference | None", "Last reference sent to the backend.", "every mover")
OUTCOME = _k(
    "outcome",
    "str",
    "Mission outcome: '' while running, 'complete' after the final landing, or what failed.",
    "Land, GatherPose, GatherFrame",
)
SAFETY_INTERVENTIONS = _k(
    "safety/interventions",
    "int",
    "Safety interventions so far (references refused or re-routed, reactive stops): the live view's count. "
    "Written by the runner for the seen-space layer (flie_bt.safety); absent (read as 0) without it.",
    "the runner (flie_bt.runner)",
)

KEYS: tuple[Key, ...] = tuple(v for v in list(globals().values()) if isinstance(v, Key))
"""Every declared key, in declaration order."""

BY_NAME: dict[str, Key] = {k.name: k for k in KEYS}


def absolute(name: str) -> str:
    """``"pose"`` -> ``"/flie/pose"``; absolute names are returned unchanged."""
    return name if name.startswith("/") else f"{NAMESPACE}/{name}"


def markdown_table() -> str:
    """All keys as a Markdown table, for docs/behaviours.md."""
    lines = ["| key | type | meaning | written by |", "|---|---|---|---|"]
    for k in KEYS:
        cells = (k.type, k.doc, k.writers)
        typ, doc, writers = (c.replace("|", "\\|") for c in cells)
        lines.append(f"| `{k.name}` | {typ} | {doc} | {writers} |")
    return "\n".join(lines)
