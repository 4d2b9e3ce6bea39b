"""Position NMPC on the LTU attitude-thrust model, plus the yaw loop (paper section 3).

The NMPC turns a position (and optional velocity) reference into the attitude-thrust command a
PixHawk-like flight controller takes; a separate :class:`YawController` gives ψ̇, and
:class:`Controller` joins them into the paper's ``u = [φ, θ, ψ̇, T]``.

Formulation (multiple shooting, RK4, horizon ``N`` steps of ``dt``):

* The predicted state is augmented with the input applied in the previous step,
  ``z = [p, v, φ, θ, T, φ_ref, θ_ref]`` (11), and the decision at each stage is the input *increment*
  ``Δu = [ΔT, Δφ_ref, Δθ_ref]`` (3): ``z_{k+1} = [F(x_k, u_k + Δu_k, ψ_k), u_k + Δu_k]``. The rate limits
  |Δφ_ref|, |Δθ_ref| ≤ 0.1 rad a step then become simple bounds on Δu, the input box becomes simple
  bounds on z, and every term stays stage-wise — the structure fatrop's Riccati solver exploits.
* Frame: world ENU. The yaw over the horizon is a per-stage parameter ψ_0..ψ_{N−1}: the yaw loop's
  own prediction (:meth:`YawController.predict`, used by :class:`Controller`) or, if only a rate is
  given, ``ψ_k = ψ_0 + ψ̇ k dt``. So φ and θ are the vehicle's Euler roll and pitch — tilts in the
  heading frame, which is what the attitude loop takes; no rotation of the output is needed, and a
  turn while translating is anticipated. See :mod:`flie_bt.control.model`.
* Cost, summed over k = 1..N (terminal stage weighted by ``terminal_weight``)::

      |p_k − p_ref,k|²_Qp + |v_k − v_ref|²_Qv + |[φ_k, θ_k]|²_Qa + |u_k − u_hover|²_R + |Δu_{k−1}|²_Rd

  with ``p_ref,k = p_ref + v_ref k dt`` (a constant-velocity reference when ``reference_velocity`` is
  given, a set point otherwise). Default weights are tuned on the model for a well-damped 0.4 m step
  (see tests/test_nmpc.py and benchmarks/nmpc.py).
* Attitude bounds |φ|, |θ| ≤ 0.4 are imposed on the *references* φ_ref, θ_ref (with K = 1 and a first-
  order lag the predicted attitude then stays inside too); not on the measured attitude, so a
  disturbed initial state never makes the problem infeasible. With input-only constraints the problem
  is always feasible.

Solvers (all on the same NLP, all built once per :class:`Nmpc` and reused):

* ``"rti"`` (default): real-time iteration — one Gauss-Newton SQP step per control step from the
  shifted previous solution, the QP solved by hpipm (Riccati interior point on the stage structure).
  The cost is a sum of squares of affine terms, so its Hessian is constant; only the gaps, the gradient
  and the dynamics Jacobian are evaluated per call. By default the step runs compiled to C
  (:mod:`flie_bt.control.nmpc_codegen`, ~3× faster than in process); closed-loop trajectories stay
  within a few mm of the converged solvers' (tests/test_nmpc.py, tests/test_nmpc_codegen.py).
* ``"sqp"``: sqpmethod + hpipm iterated to convergence (exact Hessian).
* ``"fatrop"``: fatrop interior point, stage structure detected (``structure_detection="auto"``).
* ``"ipopt"``: the baseline (benchmarks/nmpc.py), same warm start.

Failures never raise: a NaN state or reference, a solver error, a non-converged solve, or (when
``time_budget_s`` is set) a late one gives ``ok=False`` and a safe command — the previous plan's next
input for up to ``fallback_steps`` consecutive failures, then the PD position hold of
:mod:`flie_bt.control.hold` on the set point (level attitude at hover thrust only when the state or the
set point is not finite, so there is nothing to hold against).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flie_bt.control import nmpc_codegen
from flie_bt.control.hold import HoldGains, hold_command
from flie_bt.control.model import NU, NX, ModelParams, continuous_dynamics, rk4_step

NZ = NX + NU  # augmented stage state: model state + input applied in the previous step


@dataclass(frozen=True)
class NmpcParams:
    """Horizon, bounds and weights. Model values are the LTU ones (docs/nmpc.md)."""

    model: ModelParams = field(default_factory=ModelParams)
    horizon: int = 40  # N (15 also works)
    dt: float = 0.05  # s
    thrust_min: float = 3.0  # m/s² (mass-normalised)
    thrust_max: float = 15.5
    tilt_max: float = 0.4  # rad, bound on φ_ref and θ_ref
    tilt_rate_max: float = 0.1  # rad per step, bound on |Δφ_ref|, |Δθ_ref|
    thrust_rate_max: float = math.inf  # m/s² per step (the LTU formulation leaves T's rate free)
    # Weights (diagonals). Position error dominates; attitude and input terms damp the response.
    q_position: tuple[float, float, float] = (10.0, 10.0, 10.0)
    q_velocity: tuple[float, float, float] = (2.0, 2.0, 2.0)
    q_attitude: tuple[float, float] = (1.0, 1.0)
    r_input: tuple[float, float, float] = (0.3, 8.0, 8.0)  # on [T − g, φ_ref, θ_ref]
    r_rate: tuple[float, float, float] = (0.3, 30.0, 30.0)  # on [ΔT, Δφ_ref, Δθ_ref]
    terminal_weight: float = 5.0  # multiplies the state weights at k = N
    max_iter: int = 50
    time_budget_s: float | None = None  # wall-clock limit per solve; None = off (deterministic sims)
    fallback_steps: int = 5  # failed solves served from the previous plan before the position hold
    hold: HoldGains = field(default_factory=HoldGains)  # the fallback's PD position hold


# hpipm's return codes, named as CasADi's conic names them where it has a name
_HPIPM_STATUS = {
    -1: "QP data evaluation failed",
    0: "SOLVER_RET_SUCCESS",
    1: "SOLVER_RET_LIMITED",
    2: "hpipm: minimum step length",
    3: "SOLVER_RET_NAN",
    4: "hpipm: inconsistent equality constraints",
}


@dataclass(frozen=True)
class NmpcResult:
    """One NMPC solve: the attitude-thrust command for the next ``dt`` and how it was obtained."""

    roll_cmd: float  # rad, φ_ref in the heading frame
    pitch_cmd: float  # rad, θ_ref in the heading frame
    thrust: float  # m/s², mass-normalised (hover = g)
    ok: bool
    solve_time_s: float  # wall time of the whole call
    status: str
    iterations: int = 0


def _validate(p: NmpcParams) -> None:
    """Reject parameter sets the solver would silently mis-handle (a YAML typo must not fly)."""
    problems = []
    if int(p.horizon) != p.horizon or p.horizon < 1:
        problems.append(f"horizon must be an integer >= 1 (got {p.horizon!r})")
    if not p.dt > 0:
        problems.append(f"dt must be > 0 (got {p.dt!r})")
    if not 0 < p.thrust_min < p.model.gravity < p.thrust_max:
        problems.append("need 0 < thrust_min < gravity < thrust_max (hover must be feasible)")
    if not (p.tilt_max > 0 and p.tilt_rate_max > 0 and p.thrust_rate_max > 0):
        problems.append("tilt_max, tilt_rate_max and thrust_rate_max must be > 0")
    weights = (*p.q_position, *p.q_velocity, *p.q_attitude, *p.r_input, *p.r_rate, p.terminal_weight)
    if len(weights) != 15 or not all(math.isfinite(w) and w >= 0 for w in weights):
        problems.append("weights must be finite and >= 0 (3 + 3 + 2 + 3 + 3 values and terminal_weight)")
    if min(p.r_rate) <= 0:
        problems.append("r_rate must be > 0 (the QP needs a positive-definite input weight)")
    if problems:
        raise ValueError("invalid NmpcParams: " + "; ".join(problems))


class YawController:
    """P loop on the wrapped yaw error with a rate limit: ψ̇ = clip(k · wrap(ψ_ref − ψ), ±max_rate).

    The wrap makes it turn the short way across ±π; the limit keeps the camera's view change slow
    enough for the depth and ORB pipelines.
    """

    def __init__(self, gain: float = 1.5, max_rate: float = 0.8) -> None:
        self.gain = float(gain)
        self.max_rate = float(max_rate)

    def rate(self, yaw: float, yaw_ref: float) -> float:
        """Yaw-rate command (rad/s); 0 for a non-finite input."""
        err = math.remainder(float(yaw_ref) - float(yaw), 2.0 * math.pi) if math.isfinite(yaw_ref) else 0.0
        if not math.isfinite(err):
            return 0.0
        return float(np.clip(self.gain * err, -self.max_rate, self.max_rate))

    def predict(self, yaw: float, yaw_ref: float, steps: int, dt: float) -> np.ndarray:
        """Headings ψ_0..ψ_{steps−1} this loop will fly (ψ_0 = yaw, Euler steps of ``dt``): the NMPC's
        per-stage yaw, so a rate-limited turn that stops at ψ_ref is predicted as one."""
        out = np.empty(steps)
        psi = float(yaw)
        for k in range(steps):
            out[k] = psi
            psi += dt * self.rate(psi, yaw_ref)
        return out


class Nmpc:
    """The position NMPC. Build once (slow), then call :meth:`solve` every control step (fast)."""

    SOLVERS = ("fatrop", "sqp", "rti", "ipopt")

    def __init__(
        self,
        params: NmpcParams = NmpcParams(),
        solver: str = "rti",
        solver_options: dict | None = None,
        codegen: bool = True,
    ) -> None:
        """``codegen`` (RTI only): run the step compiled to C (:mod:`flie_bt.control.nmpc_codegen`,
        compiled once per problem and cached on disk); False, or no working C compiler, keeps it in
        process. ``self.compiled`` says which one runs."""
        if solver not in self.SOLVERS:
            raise ValueError(f"unknown NMPC solver {solver!r}; choose one of {self.SOLVERS}")
        _validate(params)
        self.params = params
        self.solver_name = solver
        self._hover = np.array([params.model.gravity, 0.0, 0.0])
        self._u_lo = np.array([params.thrust_min, -params.tilt_max, -params.tilt_max])
        self._u_hi = np.array([params.thrust_max, params.tilt_max, params.tilt_max])
        self._du_hi = np.array([params.thrust_rate_max, params.tilt_rate_max, params.tilt_rate_max])
        self._codegen = codegen
        self.compiled: nmpc_codegen.CompiledRti | None = None
        self._build(solver_options or {})
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build(self, user_options: dict) -> None:
        p = self.params
        n = p.horizon
        z_sym = [ca.SX.sym(f"z{k}", NZ) for k in range(n + 1)]
        du_sym = [ca.SX.sym(f"du{k}", NU) for k in range(n)]
        # parameters: z_init (11), p_ref (3), v_ref (3), yaw at stages 0..N-1 (N)
        par = ca.SX.sym("par", NZ + 6 + n)
        z_init, p_ref, v_ref = par[:NZ], par[NZ : NZ + 3], par[NZ + 3 : NZ + 6]
        yaws = par[NZ + 6 :]

        qp, qv, qa = (np.array(w, dtype=float) for w in (p.q_position, p.q_velocity, p.q_attitude))
        r_in, r_du = np.array(p.r_input, dtype=float), np.array(p.r_rate, dtype=float)
        hover = ca.DM(self._hover)

        def rk4(x, u, yaw):
            k1 = continuous_dynamics(x, u, yaw, p.model)
            k2 = continuous_dynamics(x + p.dt / 2 * k1, u, yaw, p.model)
            k3 = continuous_dynamics(x + p.dt / 2 * k2, u, yaw, p.model)
            k4 = continuous_dynamics(x + p.dt * k3, u, yaw, p.model)
            return x + p.dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        w, g, equality, lbw, ubw = [], [], [], [], []
        cost = 0
        u_lo = np.array([p.thrust_min, -p.tilt_max, -p.tilt_max])
        u_hi = np.array([p.thrust_max, p.tilt_max, p.tilt_max])
        du_hi = np.array([p.thrust_rate_max, p.tilt_rate_max, p.tilt_rate_max])
        for k in range(n + 1):
            zk = z_sym[k]
            w.append(zk)
            lbw.append(np.concatenate([np.full(NX, -np.inf), u_lo if k > 0 else np.full(NU, -np.inf)]))
            ubw.append(np.concatenate([np.full(NX, np.inf), u_hi if k > 0 else np.full(NU, np.inf)]))
            if k > 0:
                scale = p.terminal_weight if k == n else 1.0
                e_p = zk[0:3] - (p_ref + v_ref * (k * p.dt))
                e_v = zk[3:6] - v_ref
                e_a = zk[6:8]
                e_u = zk[8:11] - hover
                cost += scale * (ca.sum1(qp * e_p**2) + ca.sum1(qv * e_v**2) + ca.sum1(qa * e_a**2))
                cost += ca.sum1(r_in * e_u**2)
            if k < n:
                duk = du_sym[k]
                w.append(duk)
                lbw.append(-du_hi)
                ubw.append(du_hi)
                cost += ca.sum1(r_du * duk**2)
                u_app = zk[NX:NZ] + duk
                x_next = rk4(zk[:NX], u_app, yaws[k])
                g.append(z_sym[k + 1] - ca.vertcat(x_next, u_app))
                equality += [True] * NZ
                if k == 0:
                    g.append(zk - z_init)
                    equality += [True] * NZ

        self._n_w = sum(int(v.numel()) for v in w)
        self._n_g = sum(int(v.numel()) for v in g)
        self._lbw = np.concatenate(lbw)
        self._ubw = np.concatenate(ubw)
        self._lbw[~np.isfinite(self._lbw)] = -np.inf
        self._ubw[~np.isfinite(self._ubw)] = np.inf
        # index of each stage's z and du inside w
        stride = NZ + NU
        self._z_idx = np.array([np.arange(k * stride, k * stride + NZ) for k in range(n + 1)])
        self._du_idx = np.array([np.arange(k * stride + NZ, (k + 1) * stride) for k in range(n)])

        nlp = {"x": ca.vertcat(*w), "f": cost, "g": ca.vertcat(*g), "p": par}
        if self.solver_name == "rti":
            self._build_rti(nlp, user_options)
            return
        plugin, opts = self._solver_options(equality)
        for key, val in user_options.items():
            if isinstance(val, dict) and isinstance(opts.get(key), dict):
                opts[key] = {**opts[key], **val}
            else:
                opts[key] = val
        self._solver = ca.nlpsol("nmpc", plugin, nlp, opts)

    def _build_rti(self, nlp: dict, user_options: dict) -> None:
        """Real-time iteration with a Gauss-Newton Hessian: one structured QP per control step.

        The cost is a sum of squares of affine terms, so its Hessian is constant and *is* the
        Gauss-Newton Hessian (constraint curvature dropped); only the gradient, the gaps and the
        dynamics Jacobian are evaluated per call, then hpipm (Riccati-based interior point, stage
        structure detected from the sparsity) solves the QP for the full step.
        """
        w, f, g, par = nlp["x"], nlp["f"], nlp["g"], nlp["p"]
        hess, grad = ca.hessian(f, w)
        hess_val = ca.Function("H", [w, par], [hess])(np.zeros(w.numel()), np.zeros(par.numel()))
        self._rti_hess = ca.DM(hess_val)
        self._u1_idx = self._z_idx[1, NX:NZ]
        if self._codegen and not user_options:
            self.compiled = self._build_compiled(w, par, grad)
            if self.compiled is not None:
                return
        # cse: the four RK4 stages share trig and products; merging them cuts ~25% of the instructions
        self._rti_data = ca.Function("rti_data", [w, par], [grad, g, ca.jacobian(g, w)], {"cse": True})
        # hpipm stands in ±"inf" for missing bounds; its default 1e8 wrecks the barrier scaling
        opts = {
            "error_on_fail": False,
            "inf": 1e3,
            # speed_abs + loose stationarity/complementarity: ~25% fewer cycles than "speed" (2.4 instead
            # of 3.2 IPM iterations a step), closed loop within 0.3 mm; feasibility tolerances stay tight
            "hpipm": {
                "mode": "speed_abs",
                "iter_max": self.params.max_iter,
                "res_g_max": 1e-4,
                "res_m_max": 1e-4,
            },
        }
        for key, val in user_options.items():
            opts[key] = (
                {**opts[key], **val} if isinstance(val, dict) and isinstance(opts.get(key), dict) else val
            )
        jac_sp = self._rti_data.sparsity_out(2)
        self._solver = ca.conic("nmpc_qp", "hpipm", {"h": self._rti_hess.sparsity(), "a": jac_sp}, opts)
        # Everything around the QP stays in casadi: a numpy <-> DM conversion of a 571-vector costs
        # ~30-55 µs from Python, several of which per step were ~15% of the solve.
        w_prev = ca.SX.sym("w_prev", w.numel())
        w0 = ca.vertcat(
            *[ca.SX(0) if j is None else (par[-1 - j] if j < 0 else w_prev[j]) for j in self._shift_sources()]
        )
        grad0, gap0, jac0 = self._rti_data(w0, par)
        self._rti_prep = ca.Function(
            "rti_prep",
            [w_prev, par],
            [w0, grad0, jac0, -gap0, ca.DM(self._lbw) - w0, ca.DM(self._ubw) - w0],
            {"cse": True},
        )
        dx = ca.SX.sym("dx", w.numel())
        w0_sym = ca.SX.sym("w0", w.numel())
        w_new = w0_sym + dx
        u1 = w_new[[int(i) for i in self._z_idx[1, NX:NZ]]]
        self._rti_post = ca.Function("rti_post", [w0_sym, dx], [w_new, u1])

    def _build_compiled(self, w: ca.SX, par: ca.SX, grad: ca.SX) -> nmpc_codegen.CompiledRti | None:
        """The same RTI step in C: the QP data from one RK4 stage mapped over the horizon, hpipm on
        the same QP with the fixed initial stage eliminated and only the finite bounds passed."""
        p = self.params
        z, du, yaw = ca.SX.sym("z", NZ), ca.SX.sym("du", NU), ca.SX.sym("yaw")
        u_app = z[NX:NZ] + du
        f = ca.vertcat(rk4_step(z[:NX], u_app, yaw, p.dt, p.model), u_app)
        stage = ca.Function(
            "flie_rti_stage", [z, du, yaw], [f, ca.densify(ca.jacobian(f, ca.vertcat(z, du)))], {"cse": True}
        )
        grad_fn = ca.Function("flie_rti_grad", [w, par], [grad], {"cse": True})
        n_par = int(par.numel())
        qp_data = nmpc_codegen.qp_data_function(stage, grad_fn, self._z_idx, self._du_idx, n_par, NZ + 6)
        path = nmpc_codegen.build(nmpc_codegen.source(qp_data))
        if path is None:
            return None
        hess = self._rti_hess.full()
        q_blocks = np.array([hess[np.ix_(i, i)] for i in self._z_idx[1:]])
        r_blocks = np.array([hess[np.ix_(i, i)] for i in self._du_idx])
        blocks = np.zeros_like(hess)
        for i in (*self._z_idx[1:], *self._du_idx):
            blocks[np.ix_(i, i)] = hess[np.ix_(i, i)]
        if not np.array_equal(blocks, hess):  # the driver takes stage-diagonal Hessian blocks (no S, no z_0)
            raise AssertionError("RTI Hessian is not stage-block diagonal")
        bounded = np.isfinite(self._lbw) | np.isfinite(self._ubw)
        bounded_z = [np.zeros(0, int)] + [np.flatnonzero(bounded[i]) for i in self._z_idx[1:]]
        if bounded[self._z_idx[0]].any():
            raise AssertionError("the initial stage is fixed by the measured state; it has no bounds")
        bounded_du = [np.flatnonzero(bounded[i]) for i in self._du_idx] + [np.zeros(0, int)]
        n_w = self._n_w
        src = [-1 if j is None else (n_w - 1 - j if j < 0 else j) for j in self._shift_sources()]
        hpipm_inf = 1e3  # as the in-process path: hpipm takes no infinite bound
        try:
            return nmpc_codegen.CompiledRti(
                path,
                horizon=p.horizon,
                n_par=n_par,
                src=np.array(src),
                q_blocks=q_blocks,
                r_blocks=r_blocks,
                bounded_z=bounded_z,
                bounded_du=bounded_du,
                lbw=np.maximum(self._lbw, -hpipm_inf),
                ubw=np.minimum(self._ubw, hpipm_inf),
                iter_max=p.max_iter,
                tol_stat=1e-4,
                tol_comp=1e-4,
            )
        except OSError as exc:  # e.g. a cached library whose hpipm has gone
            nmpc_codegen.warn_once(f"loading {path} failed: {exc}")
            return None

    def _shift_sources(self) -> list[int | None]:
        """For each warm-start entry: its index in the previous solution, shifted one stage (the last
        stage repeated), ``-(1 + i)`` for parameter entry ``i`` (the initial stage is the measured
        state and the last applied input), or None for zero (the last increment)."""
        src: list[int | None] = list(range(self._n_w))
        for dst, org in zip(self._z_idx[:-1].ravel(), self._z_idx[1:].ravel(), strict=True):
            src[int(dst)] = int(org)
        for dst, org in zip(self._du_idx[:-1].ravel(), self._du_idx[1:].ravel(), strict=True):
            src[int(dst)] = int(org)
        for i in self._du_idx[-1]:
            src[int(i)] = None
        for j, i in enumerate(self._z_idx[0]):
            src[int(i)] = -(1 + j)
        return src

    def _solver_options(self, equality: list[bool]) -> tuple[str, dict]:
        """casadi plugin name and options for the NLP solvers (all on the same NLP)."""
        p = self.params
        base = {"expand": True, "print_time": False}
        if self.solver_name == "fatrop":
            fatrop = {"print_level": 0, "max_iter": p.max_iter, "mu_init": 1e-2, "tol": 1e-4}
            return "fatrop", {**base, "structure_detection": "auto", "equality": equality, "fatrop": fatrop}
        if self.solver_name == "sqp":
            return "sqpmethod", {
                **base,
                "print_header": False,
                "print_iteration": False,
                "print_status": False,
                "error_on_fail": False,
                "max_iter": p.max_iter,
                "tol_pr": 1e-4,
                "tol_du": 1e-4,
                "qpsol": "hpipm",  # structure (stages, gaps) detected from the QP's sparsity
                "qpsol_options": {"error_on_fail": False, "hpipm": {"mode": "speed"}},
            }
        # CasADi's IPOPT defaults (the benchmark baseline); only quiet and iteration-capped
        return "ipopt", {**base, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": p.max_iter}}

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the warm start, the last applied input and the fallback plan (e.g. after landing)."""
        self._w0: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self._plan_w = None  # the last good solution (numpy or DM); its inputs are the fallback plan
        self._plan: np.ndarray | None = None  # (N, 3) those inputs, unpacked on the first fallback
        self._plan_pos = 0
        self._failures = 0
        self._last_input = self._hover.copy()

    @property
    def last_input(self) -> np.ndarray:
        """[T, φ_ref, θ_ref] returned by the last call (the rate constraints start from it)."""
        return self._last_input.copy()

    @property
    def predicted_states(self) -> np.ndarray | None:
        """(N+1, 8) predicted model states of the last successful solve (None before one)."""
        if self._w0 is None:
            return None
        return np.asarray(self._w0).ravel()[self._z_idx[:, :NX]]

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        state: np.ndarray,
        reference_position: np.ndarray,
        reference_velocity: np.ndarray | None = None,
        yaw: float = 0.0,
        yaw_rate: float = 0.0,
        yaw_trajectory: np.ndarray | None = None,
    ) -> NmpcResult:
        """Solve once from ``state`` = [p(3), v(3), roll, pitch] (world ENU) towards the reference.

        ``yaw`` is the vehicle's current heading; the horizon's headings are ``yaw_trajectory`` (N,)
        when given (e.g. :meth:`YawController.predict`), else ``yaw + yaw_rate · k · dt``. The
        returned roll and pitch are in the current heading frame. Never raises.
        """
        t0 = time.perf_counter()
        try:
            x = np.asarray(state, dtype=float).reshape(NX)
            p_ref = np.asarray(reference_position, dtype=float).reshape(3)
            v_ref = np.zeros(3) if reference_velocity is None else np.asarray(reference_velocity, float)
            v_ref = v_ref.reshape(3)
            if yaw_trajectory is None:
                yaws = float(yaw) + float(yaw_rate) * self.params.dt * np.arange(self.params.horizon)
            else:
                yaws = np.asarray(yaw_trajectory, dtype=float).reshape(self.params.horizon)
            par = np.concatenate([x, self._last_input, p_ref, v_ref, yaws])
        except (TypeError, ValueError) as exc:
            return self._fallback(t0, f"bad input: {exc}")
        if not np.all(np.isfinite(par)):
            return self._fallback(t0, "non-finite state or reference", 0, x, p_ref, float(yaw))

        try:
            w_opt, lam_g, lam_x, converged, status, iterations, u = self._run(par)
        except Exception as exc:  # casadi raises RuntimeError on evaluation errors
            self._forget_warm_start()
            return self._fallback(t0, f"solver error: {exc}", 0, x, p_ref, float(yaw))
        if self.compiled is not None:
            finite = True  # the C step reports a non-finite solution as hpipm's NaN status
        elif isinstance(w_opt, ca.DM):
            finite = w_opt.is_regular()
        else:
            finite = bool(np.all(np.isfinite(w_opt)))
        if not converged or not finite:
            self._forget_warm_start()  # a bad iterate is a bad warm start
            return self._fallback(t0, f"solve failed: {status}", iterations, x, p_ref, float(yaw))

        if self.params.time_budget_s is not None and time.perf_counter() - t0 > self.params.time_budget_s:
            # the vehicle would already have flown the previous plan's next input: keep doing that
            self._w0, self._lam_g, self._lam_x = w_opt, lam_g, lam_x
            return self._fallback(t0, "late", iterations, x, p_ref, float(yaw))
        self._w0, self._lam_g, self._lam_x = w_opt, lam_g, lam_x
        self._plan_w, self._plan, self._plan_pos, self._failures = w_opt, None, 1, 0
        # the QP meets its bounds to its tolerance; the command sent meets them exactly
        last = self._last_input
        u = np.minimum(
            np.maximum(u, np.maximum(self._u_lo, last - self._du_hi)),
            np.minimum(self._u_hi, last + self._du_hi),
        )
        self._last_input = u
        return NmpcResult(
            float(u[1]), float(u[2]), float(u[0]), True, time.perf_counter() - t0, status, iterations
        )

    def _run(self, par: np.ndarray) -> tuple:
        """One call of the underlying solver: (w, lam_g, lam_x, converged, status, iterations, u_0)."""
        if self.compiled is not None:
            warm = self._w0 is not None  # the previous step succeeded: its QP solution is a good start
            w_prev = self._w0 if warm else self._initial_guess(par)
            w_new = np.empty(self._n_w)
            code, iterations = self.compiled.step(w_prev, par, w_new, warm)
            status = _HPIPM_STATUS.get(code, f"hpipm status {code}")
            return w_new, None, None, code == 0, status, iterations, w_new[self._u1_idx]
        if self.solver_name == "rti":
            # previous solution (a DM, shifted inside rti_prep) or, cold, the shift-invariant hold guess
            w_prev = self._w0 if self._w0 is not None else self._initial_guess(par)
            w0, grad, jac, mgap, lb_rel, ub_rel = self._rti_prep(w_prev, par)
            sol = self._solver(h=self._rti_hess, g=grad, a=jac, lba=mgap, uba=mgap, lbx=lb_rel, ubx=ub_rel)
            stats = self._solver.stats()
            w_new, u1 = self._rti_post(w0, sol["x"])
            status = str(stats.get("unified_return_status", stats.get("return_status", "unknown")))
            ok = bool(stats.get("success", False))
            return w_new, None, None, ok, status, int(stats.get("iter_count", 0)), u1.full().ravel()
        w0 = self._initial_guess(par)
        args = {"x0": w0, "p": par, "lbx": self._lbw, "ubx": self._ubw, "lbg": 0.0, "ubg": 0.0}
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
            args["lam_x0"] = self._lam_x
        sol = self._solver(**args)
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        # sqpmethod stops on a negligible step before its tolerances read "converged": accept it
        converged = bool(stats.get("success", False)) or status == "Search_Direction_Becomes_Too_Small"
        w_opt = np.asarray(sol["x"]).ravel()
        return (
            w_opt,
            np.asarray(sol["lam_g"]).ravel(),
            np.asarray(sol["lam_x"]).ravel(),
            converged,
            status,
            int(stats.get("iter_count", 0)),
            w_opt[self._z_idx[1, NX:NZ]],
        )

    def _forget_warm_start(self) -> None:
        self._w0 = None
        self._lam_g = self._lam_x = None

    def _initial_guess(self, par: np.ndarray) -> np.ndarray:
        """Shift the previous solution one stage (repeat the last); cold start: hold the initial state."""
        z_init = par[:NZ]
        if self._w0 is None:
            w0 = np.empty(self._n_w)
            w0[self._z_idx] = z_init
            w0[self._du_idx] = 0.0
            self._lam_g = self._lam_x = None
            return w0
        w0 = self._w0.copy()
        w0[self._z_idx[:-1]] = self._w0[self._z_idx[1:]]
        w0[self._du_idx[:-1]] = self._w0[self._du_idx[1:]]
        w0[self._du_idx[-1]] = 0.0
        w0[self._z_idx[0]] = z_init
        if self._lam_g is not None:
            lam_g = self._lam_g.copy()
            # shift dynamics multipliers (stage blocks of NZ; the initial-condition block sits after k=0)
            dyn = np.concatenate([np.arange(0, NZ), np.arange(2 * NZ, self._n_g)]).reshape(-1, NZ)
            lam_g[dyn[:-1].ravel()] = self._lam_g[dyn[1:].ravel()]
            self._lam_g = lam_g
            lam_x = self._lam_x.copy()
            lam_x[self._z_idx[:-1]] = self._lam_x[self._z_idx[1:]]
            lam_x[self._du_idx[:-1]] = self._lam_x[self._du_idx[1:]]
            self._lam_x = lam_x
        return w0

    def fallback(
        self,
        status: str,
        state: np.ndarray | None = None,
        reference_position: np.ndarray | None = None,
        yaw: float = 0.0,
    ) -> NmpcResult:
        """The safe command a failed solve gives, without solving (e.g. an injected controller fault).

        With ``state`` and ``reference_position`` the position hold can take over once the previous plan
        is used up; without them the last resort is level hover."""
        return self._fallback(time.perf_counter(), status, 0, state, reference_position, yaw)

    def _hold(
        self, state: np.ndarray | None, reference_position: np.ndarray | None, yaw: float
    ) -> tuple[float, float, float] | None:
        """The position hold's (roll, pitch, thrust), or None without a state and set point to hold."""
        if state is None or reference_position is None:
            return None
        return hold_command(state, reference_position, yaw, self.params.hold, self.params.model)

    def _fallback(
        self,
        t0: float,
        status: str,
        iterations: int = 0,
        state: np.ndarray | None = None,
        reference_position: np.ndarray | None = None,
        yaw: float = 0.0,
    ) -> NmpcResult:
        """Safe command: the previous plan's next input for a few steps, then the position hold."""
        self._failures += 1
        p = self.params
        if self._plan is None and self._plan_w is not None:  # unpack the last good plan only when needed
            self._plan = np.asarray(self._plan_w).ravel()[self._z_idx[1:, NX:NZ]]
        if self._plan is not None and self._plan_pos < len(self._plan) and self._failures <= p.fallback_steps:
            u = self._plan[self._plan_pos].copy()
            self._plan_pos += 1
            status += " (holding previous plan)"
        elif (held := self._hold(state, reference_position, yaw)) is not None:
            u = np.array([held[2], held[0], held[1]])
            status += " (position hold)"
        else:
            u = self._hover.copy()
            status += " (level hover)"
        self._last_input = u
        return NmpcResult(
            float(u[1]), float(u[2]), float(u[0]), False, time.perf_counter() - t0, status, iterations
        )


@dataclass(frozen=True)
class AttitudeCommand:
    """The paper's ``u = [φ, θ, ψ̇, T]`` for a PixHawk-like attitude loop (heading-frame roll/pitch)."""

    roll: float  # rad
    pitch: float  # rad
    yaw_rate: float  # rad/s
    thrust: float  # m/s², mass-normalised (hover = g)
    ok: bool  # False when the NMPC fell back to a safe command
    status: str
    solve_time_s: float


class Controller:
    """NMPC + yaw loop: position and yaw reference in, ``[φ, θ, ψ̇, T]`` out. Build once per vehicle."""

    def __init__(
        self,
        params: NmpcParams = NmpcParams(),
        solver: str = "rti",
        yaw: YawController | None = None,
    ) -> None:
        self.nmpc = Nmpc(params, solver=solver)
        self.yaw = yaw if yaw is not None else YawController()

    def command(
        self,
        state: np.ndarray,
        yaw: float,
        reference_position: np.ndarray,
        reference_yaw: float,
        reference_velocity: np.ndarray | None = None,
    ) -> AttitudeCommand:
        """One control step; ``state`` = [p, v, roll, pitch] (world ENU), ``yaw`` the measured heading."""
        yaw_rate = self.yaw.rate(yaw, reference_yaw)
        p = self.nmpc.params
        yaws = self.yaw.predict(yaw, reference_yaw, p.horizon, p.dt)
        res = self.nmpc.solve(state, reference_position, reference_velocity, yaw_trajectory=yaws)
        return AttitudeCommand(
            res.roll_cmd, res.pitch_cmd, yaw_rate, res.thrust, res.ok, res.status, res.solve_time_s
        )

    def reset(self) -> None:
        """Forget warm starts (call after landing or a long hold)."""
        self.nmpc.reset()
