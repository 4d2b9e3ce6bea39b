"""FlieBehaviour: the base class of every FLIE behaviour.

It gives each behaviour, once, what py_trees leaves to every author:

- **declared parameters** (``PARAMETERS``) validated in the constructor and exposed as ``self.params``;
- **declared blackboard keys** (``READS``/``WRITES`` of :class:`~flie_bt.keys.Key`) registered on
  one client with the constructor's ``remappings`` applied (py_trees ``register_key(remap_to=...)``);
- **the backend** handed to every node by ``BehaviourTree.setup(backend=...)``, kept as ``self.backend``;
- **a safety net**: an exception raised in ``initialise()`` or ``update()`` turns into ``FAILURE`` with the
  error in ``feedback_message`` (and ``self.last_error``), so one bad behaviour never kills the tree. This
  holds for subclasses automatically (``__init_subclass__`` wraps their methods), users' behaviours included;
- **a hold when pre-empted**: a behaviour stopped while RUNNING (``terminate(INVALID)``: a higher priority
  took over, or the runner stopped the tree) after sending a reference holds the vehicle where it is, so
  that reference is not left flying (:meth:`FlieBehaviour.terminate`).

Subclasses follow py_trees' discipline: configure in ``__init__``, connect in ``setup``, reset per run in
``initialise``, decide without blocking in ``update``, clean up in ``terminate``.
"""

from __future__ import annotations

import functools
import types
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np
import py_trees
from py_trees.common import Access, Status

from flie_bt import keys
from flie_bt.angles import wrap_angle
from flie_bt.behaviours import formatting
from flie_bt.behaviours.parameters import Parameter, resolve
from flie_bt.platform import Backend, BackendError, FlightState, Reference, VehicleState

_MISSING: Any = object()


def _guard_update(fn: Callable[[Any], Status]) -> Callable[[Any], Status]:
    @functools.wraps(fn)
    def update(self: FlieBehaviour) -> Status:
        pending = self._init_error
        if pending is not None:
            self._init_error = None
            return self._fail(pending, "initialise")
        try:
            status = fn(self)
        except Exception as error:
            return self._fail(error, "update")
        if status == Status.RUNNING:
            blocked = self._safety_block()
            if blocked is not None:
                self.feedback_message = blocked
                self.logger.warning(blocked)
                return Status.FAILURE
        return status

    update.__flie_guarded__ = True  # type: ignore[attr-defined]
    return update


def _guard_initialise(fn: Callable[[Any], None]) -> Callable[[Any], None]:
    @functools.wraps(fn)
    def initialise(self: FlieBehaviour) -> None:
        self._sent_at = None
        self._reference = None
        try:
            fn(self)
        except Exception as error:
            self._init_error = error

    initialise.__flie_guarded__ = True  # type: ignore[attr-defined]
    return initialise


def _guard_terminate(fn: Callable[[Any, Status], None]) -> Callable[[Any, Status], None]:
    @functools.wraps(fn)
    def terminate(self: FlieBehaviour, new_status: Status) -> None:
        try:
            fn(self, new_status)
        except Exception as error:  # terminate must not raise: log and carry on
            self.last_error = error
            self.logger.error(f"terminate raised {type(error).__name__}: {error}")

    terminate.__flie_guarded__ = True  # type: ignore[attr-defined]
    return terminate


class FlieBehaviour(py_trees.behaviour.Behaviour):
    """Base class: declared parameters and keys, the backend, and exceptions turned into FAILURE.

    Class attributes a subclass sets:
        PARAMETERS: the :class:`Parameter` declarations (validated by the constructor).
        READS / WRITES: the :class:`~flie_bt.keys.Key` s it reads / writes.
        NEEDS_BACKEND: whether ``setup()`` must receive ``backend=``.

    Args:
        name: the node's name in the tree (default: the class name).
        remappings: blackboard remappings, ``{declared key: storage key}``; declared keys may be given
            absolute (``/flie/pose``) or short (``pose``).
        **parameters: values for ``PARAMETERS`` (unknown names, missing required ones and bad values raise
            :class:`~flie_bt.behaviours.parameters.ParameterError`).
    """

    PARAMETERS: ClassVar[tuple[Parameter, ...]] = ()
    READS: ClassVar[tuple[keys.Key, ...]] = ()
    WRITES: ClassVar[tuple[keys.Key, ...]] = ()
    NEEDS_BACKEND: ClassVar[bool] = True

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for attr, guard in (
            ("update", _guard_update),
            ("initialise", _guard_initialise),
            ("terminate", _guard_terminate),
        ):
            fn = cls.__dict__.get(attr)
            if fn is not None and not getattr(fn, "__flie_guarded__", False):
                setattr(cls, attr, guard(fn))

    def __init__(
        self,
        name: str | None = None,
        remappings: Mapping[str, str] | None = None,
        **parameters: Any,
    ) -> None:
        super().__init__(name or type(self).__name__)
        self.parameters: dict[str, Any] = resolve(self.PARAMETERS, parameters, owner=type(self).__name__)
        self.params = types.SimpleNamespace(**self.parameters)
        self.remappings: dict[str, str] = {
            keys.absolute(k): keys.absolute(v) for k, v in (remappings or {}).items()
        }
        declared = {k.name for k in (*self.READS, *self.WRITES)} | set(self.dynamic_keys())
        unknown = set(self.remappings) - declared
        if unknown:
            raise ValueError(
                f"{type(self).__name__}: remapping of undeclared key(s) {sorted(unknown)}; "
                f"declared: {sorted(declared)}"
            )
        self.backend: Backend | None = None
        self.last_error: BaseException | None = None
        self._init_error: BaseException | None = None
        self._sent_at: float | None = None  # backend time of this activation's last reference
        self._reference: Reference | None = None  # this activation's last reference (send)
        self._frame_seen = 0  # FRAME_SEQ when this behaviour last asked for a frame
        self.blackboard = self.attach_blackboard_client(name=self.name)
        for key in self.READS:
            self.blackboard.register_key(
                key=key.name, access=Access.READ, remap_to=self.remappings.get(key.name)
            )
        for key in self.WRITES:
            self.blackboard.register_key(
                key=key.name, access=Access.WRITE, remap_to=self.remappings.get(key.name)
            )

    def dynamic_keys(self) -> tuple[str, ...]:
        """Absolute names of keys chosen by parameters (e.g. GoTo's ``key``): remappable, registered by
        the subclass. Called after ``self.params`` is set."""
        return ()

    # -- lifecycle -------------------------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        """Keep the backend passed by ``BehaviourTree.setup(backend=...)``.

        Raises:
            RuntimeError: if the behaviour needs a backend and none was given.
        """
        backend = kwargs.get("backend")
        if backend is not None:
            self.backend = backend
        if self.NEEDS_BACKEND and self.backend is None:
            raise RuntimeError(f"{self.name}: setup() needs backend=... (BehaviourTree.setup(backend=b))")

    @_guard_terminate
    def terminate(self, new_status: Status) -> None:
        """Pre-empted (INVALID while RUNNING) after sending a reference: :meth:`hold`.

        py_trees calls ``terminate`` when the behaviour ends (SUCCESS/FAILURE: its last reference is
        where it meant the vehicle to be, and the next behaviour sends its own), and with INVALID when it
        is stopped, also long after it ended (a composite resetting its children): only a stop while
        RUNNING is a pre-emption. A subclass that cleans up more calls ``super().terminate(new_status)``.
        """
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.hold()

    def hold(self) -> Reference | None:
        """Hold the vehicle where it is now, if it is flying this activation's last reference; None (nothing
        sent) otherwise.

        Only while FLYING and only when no one has commanded the vehicle since: ``/flie/reference`` (which
        :meth:`send` writes, so the behaviour must declare it) still holds this activation's reference.
        A landing (GatherFrame's after a camera failure; a reference would cancel it) or another
        behaviour's reference stands; so does the runner's hold-and-land, which follows the stop.
        """
        if self._reference is None or self.backend is None:
            return None
        if not self.blackboard.is_registered(keys.REFERENCE.name, Access.WRITE):
            return None
        if self.read(keys.REFERENCE, None) is not self._reference:
            return None
        state = self.backend.state()
        if state.flight_state != FlightState.FLYING:
            return None
        try:
            reference = self.send(state.position, state.yaw)
        except BackendError as refusal:  # e.g. outside the geofence: whoever stopped the tree lands it
            self.logger.warning(f"pre-empted; the hold was refused: {refusal}")
            return None
        self.feedback_message = f"pre-empted: holding at {formatting.pose(state.position, state.yaw)}"
        return reference

    def _safety_block(self) -> str | None:
        """The safety layer's block, when it stopped the vehicle after this behaviour's last reference
        (flie_bt.safety: the tree must re-plan); None otherwise."""
        if self._sent_at is None or self.backend is None:
            return None
        state = self.backend.state()
        since = state.safety_block_since
        if state.safety_block is None or since is None or since < self._sent_at:
            return None
        return f"safety: {state.safety_block}"

    def _fail(self, error: BaseException, where: str) -> Status:
        self.last_error = error
        self.feedback_message = f"error in {where}: {type(error).__name__}: {error}"
        self.logger.error(self.feedback_message)
        return Status.FAILURE

    # -- blackboard helpers ----------------------------------------------------------------------------
    def read(self, key: keys.Key, default: Any = _MISSING) -> Any:
        """The value of a declared key; ``default`` if it is not on the blackboard yet (else KeyError)."""
        try:
            return self.blackboard.get(key.name)
        except KeyError:
            if default is _MISSING:
                where = self.storage_name(key)
                raise KeyError(f"blackboard key '{where}' has not been written yet") from None
            return default

    def write(self, key: keys.Key, value: Any) -> None:
        """Write a declared key (through any remapping)."""
        self.blackboard.set(key.name, value)

    def storage_name(self, key: keys.Key) -> str:
        """Where a declared key is stored after remapping."""
        return self.remappings.get(key.name, key.name)

    # -- frame requests ------------------------------------------------------------------------------
    def request_frame(self) -> None:
        """Ask GatherFrame for a capture on the next tick (needs FRAME_REQUEST written, FRAME_SEQ read)."""
        self._frame_seen = int(self.read(keys.FRAME_SEQ, 0))
        self.write(keys.FRAME_REQUEST, True)

    def frame_arrived(self) -> bool:
        """True once a frame captured after the last :meth:`request_frame` is on the blackboard."""
        return int(self.read(keys.FRAME_SEQ, 0)) > self._frame_seen

    # -- vehicle helpers -------------------------------------------------------------------------------
    def pose(self) -> VehicleState:
        """ξ from the blackboard (GatherPose must run earlier in the tick)."""
        try:
            return self.blackboard.get(keys.POSE.name)
        except KeyError:
            raise KeyError(
                f"no pose on the blackboard ('{self.storage_name(keys.POSE)}'): put GatherPose at the front "
                "of the tree"
            ) from None

    def send(self, position: np.ndarray, yaw: float) -> Reference:
        """Send a position+yaw reference to the backend and record it on the blackboard (if declared)."""
        assert self.backend is not None, "setup(backend=...) was not called"
        reference = Reference(np.asarray(position, dtype=float).copy(), float(wrap_angle(float(yaw))))
        self.backend.set_reference(reference)
        self._sent_at = self.backend.time()
        self._reference = reference
        if self.blackboard.is_registered(keys.REFERENCE.name, Access.WRITE):
            self.write(keys.REFERENCE, reference)
        return reference


class Arrival:
    """Decides when the vehicle has *reached* a pose: within tolerances for ``settle_time`` seconds.

    Args:
        position_tolerance: m (Euclidean).
        yaw_tolerance: rad.
        settle_time: s of backend time the vehicle must stay within tolerance.
    """

    def __init__(self, position_tolerance: float, yaw_tolerance: float, settle_time: float) -> None:
        self.position_tolerance = position_tolerance
        self.yaw_tolerance = yaw_tolerance
        self.settle_time = settle_time
        self._since: float | None = None

    def reset(self) -> None:
        """Forget any settling in progress (call when the target changes)."""
        self._since = None

    def errors(self, state: VehicleState, position: np.ndarray, yaw: float | None) -> tuple[float, float]:
        """(position error m, |yaw error| rad) of ``state`` against the target."""
        offset = np.asarray(state.position, dtype=float) - np.asarray(position, dtype=float)
        dp = float(np.linalg.norm(offset))
        dy = 0.0 if yaw is None else abs(float(wrap_angle(state.yaw - yaw)))
        return dp, dy

    def update(self, state: VehicleState, position: np.ndarray, yaw: float | None) -> bool:
        """True once ``state`` has stayed within tolerance of the target for ``settle_time``."""
        dp, dy = self.errors(state, position, yaw)
        if dp <= self.position_tolerance and dy <= self.yaw_tolerance:
            if self._since is None:
                self._since = state.stamp
            return state.stamp - self._since >= self.settle_time - 1e-9
        self._since = None
        return False
