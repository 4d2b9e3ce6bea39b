"""The RTI step of :class:`flie_bt.control.nmpc.Nmpc` compiled to C, built once per problem and cached.

Why: in process, one RTI step spends most of its time outside the arithmetic — CasADi's SX virtual
machine for the QP data, numpy↔DM conversions, and a hpipm call through ``ca.conic`` that mallocs and
re-creates hpipm's workspace every call and bounds every variable (±``inf``, 1,164 inequalities, the
initial-state equality as two of them). Here:

* CasADi generates the QP data — gaps, the stage Jacobians ``[A_k B_k]`` (one RK4 stage function
  ``map``-ped over the horizon, so the C stays a few kB whatever N) and the gradient;
* a small driver (below, plain C) keeps hpipm's memory from call to call, passes only the finite
  bounds (the input box and the rate limits), eliminates the fixed initial stage (``nx_0 = 0``) and
  starts each QP from the previous one's primal-dual solution shifted one stage: the same QP, solved
  to the same tolerances by the same Riccati IPM in hpipm's ``speed_abs`` mode;
* Python hands it numpy buffers through ctypes: no DM, no per-call allocation besides the result.

The shared library is compiled and cached by :mod:`flie_bt.native` (``$FLIE_BT_CC``,
``$FLIE_BT_CACHE_DIR``), keyed also by the casadi install whose hpipm it links. :func:`build` returns
None (and logs one warning per process) when no compiler works; the caller then keeps the in-process
path.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import casadi as ca
import numpy as np

from flie_bt import native

CFLAGS = ("-O2", "-fPIC", "-shared")
FALLBACK = native.Fallback(logging.getLogger(__name__), "the NMPC runs in process (slower)")

_DRIVER = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_sol.h>
#include <blasfeo_d_aux.h>

/* One RTI step for the stage layout of flie_bt.control.nmpc: w = [z_0, du_0, ..., z_{N-1}, du_{N-1}, z_N]. */
typedef struct {
  int N, nz, nu, nw, npar;
  int *src, *nbx, *nbu, *idxbx, *idxbu;  /* shift table; finite bounds per stage (offsets into z_k/du_k) */
  double *lbw, *ubw, *w0, *b, *ab, *g, *lb, *ub, *step;
  const double **arg; double **res; casadi_int *iw; double *w;
  void *mem[5];  /* hpipm's dim, qp, sol, arg and workspace, kept from call to call */
  struct d_ocp_qp_dim dim; struct d_ocp_qp qp; struct d_ocp_qp_sol sol;
  struct d_ocp_qp_ipm_arg ipm_arg; struct d_ocp_qp_ipm_ws ws;
} rti_t;

CASADI_SYMBOL_EXPORT void rti_free(rti_t *m) {
  if (!m) return;
  free(m->src); free(m->nbx); free(m->nbu); free(m->idxbx); free(m->idxbu);
  free(m->lbw); free(m->ubw); free(m->w0); free(m->b); free(m->ab); free(m->g); free(m->lb); free(m->ub);
  free(m->step); free(m->arg); free(m->res); free(m->iw); free(m->w);
  for (int i = 0; i < 5; ++i) free(m->mem[i]);
  free(m);
}

static void *dup(const void *p, size_t n) {
  void *q = malloc(n ? n : 1);
  if (q && n) memcpy(q, p, n);
  return q;
}

CASADI_SYMBOL_EXPORT rti_t *rti_create(int N, int nz, int nu, int npar, const int *src, const double *Q,
    const double *R, const int *nbx, const int *idxbx, const int *nbu, const int *idxbu,
    const double *lbw, const double *ubw, int iter_max, double tol_stat, double tol_comp) {
  int k, nbx_t = 0, nbu_t = 0, *nx, *nuv, *ng, *ns, *ix, *iu;
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  rti_t *m = calloc(1, sizeof(rti_t));
  if (!m) return NULL;
  m->N = N; m->nz = nz; m->nu = nu; m->nw = N * (nz + nu) + nz; m->npar = npar;
  for (k = 0; k <= N; ++k) { nbx_t += nbx[k]; nbu_t += nbu[k]; }
  m->src = dup(src, sizeof(int) * m->nw);
  m->nbx = dup(nbx, sizeof(int) * (N + 1)); m->nbu = dup(nbu, sizeof(int) * (N + 1));
  m->idxbx = dup(idxbx, sizeof(int) * nbx_t); m->idxbu = dup(idxbu, sizeof(int) * nbu_t);
  m->lbw = dup(lbw, sizeof(double) * m->nw); m->ubw = dup(ubw, sizeof(double) * m->nw);
  m->w0 = malloc(sizeof(double) * m->nw); m->g = malloc(sizeof(double) * m->nw);
  m->step = malloc(sizeof(double) * (nz + nu));
  m->b = malloc(sizeof(double) * N * nz); m->ab = malloc(sizeof(double) * N * nz * (nz + nu));
  m->lb = malloc(sizeof(double) * (nz + nu)); m->ub = malloc(sizeof(double) * (nz + nu));
  flie_rti_qpdata_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  m->arg = malloc(sizeof(double *) * (sz_arg > 2 ? sz_arg : 2));
  m->res = malloc(sizeof(double *) * (sz_res > 3 ? sz_res : 3));
  m->iw = malloc(sizeof(casadi_int) * (sz_iw ? sz_iw : 1)); m->w = malloc(sizeof(double) * (sz_w ? sz_w : 1));

  nx = malloc(sizeof(int) * (N + 1)); nuv = malloc(sizeof(int) * (N + 1));
  ng = calloc(N + 1, sizeof(int)); ns = calloc(N + 1, sizeof(int));
  for (k = 0; k <= N; ++k) { nx[k] = k ? nz : 0; nuv[k] = k < N ? nu : 0; }
  m->mem[0] = malloc(d_ocp_qp_dim_memsize(N));
  d_ocp_qp_dim_create(N, &m->dim, m->mem[0]);
  d_ocp_qp_dim_set_all(nx, nuv, m->nbx, m->nbu, ng, ns, &m->dim);
  m->mem[1] = malloc(d_ocp_qp_memsize(&m->dim));
  d_ocp_qp_create(&m->dim, &m->qp, m->mem[1]);
  m->mem[2] = malloc(d_ocp_qp_sol_memsize(&m->dim));
  d_ocp_qp_sol_create(&m->dim, &m->sol, m->mem[2]);
  m->mem[3] = malloc(d_ocp_qp_ipm_arg_memsize(&m->dim));
  d_ocp_qp_ipm_arg_create(&m->dim, &m->ipm_arg, m->mem[3]);
  d_ocp_qp_ipm_arg_set_default(SPEED_ABS, &m->ipm_arg);
  d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &m->ipm_arg);
  d_ocp_qp_ipm_arg_set_tol_stat(&tol_stat, &m->ipm_arg);
  d_ocp_qp_ipm_arg_set_tol_comp(&tol_comp, &m->ipm_arg);
  m->mem[4] = malloc(d_ocp_qp_ipm_ws_memsize(&m->dim, &m->ipm_arg));
  d_ocp_qp_ipm_ws_create(&m->dim, &m->ipm_arg, &m->ws, m->mem[4]);
  free(nx); free(nuv); free(ng); free(ns);

  /* constant data: Hessian blocks and which entries are bounded */
  ix = m->idxbx; iu = m->idxbu;
  for (k = 0; k <= N; ++k) {
    if (k > 0) {
      d_ocp_qp_set_Q(k, (double *)Q + (k - 1) * nz * nz, &m->qp);
      d_ocp_qp_set_idxbx(k, ix, &m->qp);
    }
    if (k < N) {
      d_ocp_qp_set_R(k, (double *)R + k * nu * nu, &m->qp);
      d_ocp_qp_set_idxbu(k, iu, &m->qp);
    }
    ix += m->nbx[k]; iu += m->nbu[k];
  }
  return m;
}

/* Move the previous QP solution one stage earlier, as the warm start of w is (the last stages repeat). */
static void shift_solution(rti_t *m) {
  struct d_ocp_qp_sol *s = &m->sol;
  int k, nb0 = m->nbu[0], nb1 = m->nbu[1] + m->nbx[1];
  blasfeo_dveccp(m->nu, &s->ux[1], 0, &s->ux[0], 0);
  blasfeo_dveccp(nb0, &s->lam[1], 0, &s->lam[0], 0);
  blasfeo_dveccp(nb0, &s->lam[1], nb1, &s->lam[0], nb0);
  blasfeo_dveccp(nb0, &s->t[1], 0, &s->t[0], 0);
  blasfeo_dveccp(nb0, &s->t[1], nb1, &s->t[0], nb0);
  for (k = 0; k < m->N - 1; ++k) blasfeo_dveccp(m->nz, &s->pi[k + 1], 0, &s->pi[k], 0);
  for (k = 1; k < m->N - 1; ++k) {
    int nb = 2 * (m->nbu[k] + m->nbx[k]);
    blasfeo_dveccp(m->nz + m->nu, &s->ux[k + 1], 0, &s->ux[k], 0);
    blasfeo_dveccp(nb, &s->lam[k + 1], 0, &s->lam[k], 0);
    blasfeo_dveccp(nb, &s->t[k + 1], 0, &s->t[k], 0);
  }
}

/* w_prev, par in; w_new out (w0 + QP step); info = [hpipm status, iterations]. Returns the status.
   warm: start the IPM from the previous QP's primal-dual solution shifted one stage (hpipm's
   warm_start 2, which floors slacks and multipliers at 0.1), asked for only after a successful step;
   else hpipm's cold start. hpipm's speed_abs mode exits on complementarity alone, so from such a start
   the bounds can come out slightly violated (<1e-3): the caller clips the command. */
CASADI_SYMBOL_EXPORT int rti_solve(rti_t *m, const double *w_prev, const double *par, double *w_new,
    int *info, int warm) {
  int k, i, N = m->N, nz = m->nz, nu = m->nu, stride = nz + nu, status, iter, ws = warm ? 2 : 0;
  const int *ix = m->idxbx, *iu = m->idxbu;
  for (i = 0; i < m->nw; ++i) {
    int s = m->src[i];
    m->w0[i] = s < 0 ? 0.0 : (s < m->nw ? w_prev[s] : par[s - m->nw]);
  }
  m->arg[0] = m->w0; m->arg[1] = par;
  m->res[0] = m->b; m->res[1] = m->ab; m->res[2] = m->g;
  if (flie_rti_qpdata(m->arg, m->res, m->iw, m->w, 0)) { info[0] = -1; info[1] = 0; return -1; }
  for (k = 0; k <= N; ++k) {
    const double *z = m->w0 + k * stride, *du = z + nz;
    if (k < N) {
      double *ab = m->ab + k * nz * stride;
      if (k > 0) d_ocp_qp_set_A(k, ab, &m->qp);
      d_ocp_qp_set_B(k, ab + nz * nz, &m->qp);
      d_ocp_qp_set_b(k, m->b + k * nz, &m->qp);
      d_ocp_qp_set_r(k, m->g + k * stride + nz, &m->qp);
      for (i = 0; i < m->nbu[k]; ++i) {
        m->lb[i] = m->lbw[k * stride + nz + iu[i]] - du[iu[i]];
        m->ub[i] = m->ubw[k * stride + nz + iu[i]] - du[iu[i]];
      }
      d_ocp_qp_set_lbu(k, m->lb, &m->qp); d_ocp_qp_set_ubu(k, m->ub, &m->qp);
    }
    if (k > 0) {
      d_ocp_qp_set_q(k, m->g + k * stride, &m->qp);
      for (i = 0; i < m->nbx[k]; ++i) {
        m->lb[i] = m->lbw[k * stride + ix[i]] - z[ix[i]];
        m->ub[i] = m->ubw[k * stride + ix[i]] - z[ix[i]];
      }
      d_ocp_qp_set_lbx(k, m->lb, &m->qp); d_ocp_qp_set_ubx(k, m->ub, &m->qp);
    }
    ix += m->nbx[k]; iu += m->nbu[k];
  }
  if (warm) shift_solution(m);
  d_ocp_qp_ipm_arg_set_warm_start(&ws, &m->ipm_arg);
  d_ocp_qp_ipm_solve(&m->qp, &m->sol, &m->ipm_arg, &m->ws);
  d_ocp_qp_ipm_get_status(&m->ws, &status);
  d_ocp_qp_ipm_get_iter(&m->ws, &iter);
  memcpy(w_new, m->w0, sizeof(double) * m->nw);  /* the fixed initial stage z_0 takes no step */
  for (k = 0; k <= N; ++k) {
    double *wk = w_new + k * stride;
    if (k > 0) { d_ocp_qp_sol_get_x(k, &m->sol, m->step); for (i = 0; i < nz; ++i) wk[i] += m->step[i]; }
    if (k < N) { d_ocp_qp_sol_get_u(k, &m->sol, m->step); for (i = 0; i < nu; ++i) wk[nz + i] += m->step[i]; }
  }
  for (i = 0; i < m->nw && status == 0; ++i)
    if (!isfinite(w_new[i])) status = 3; /* hpipm's NAN_SOL: a bad iterate is no warm start */
  info[0] = status; info[1] = iter;
  return status;
}
"""


def _casadi_lib_dir() -> Path:
    return Path(ca.__file__).parent


def qp_data_function(
    stage: ca.Function, grad: ca.Function, z_idx: np.ndarray, du_idx: np.ndarray, n_par: int, yaw_offset: int
) -> ca.Function:
    """``flie_rti_qpdata(w0, par) -> (b, [A B], grad)`` from one stage function mapped over the horizon.

    ``stage(z, u, yaw) -> (f, J)`` gives the next stage state and its Jacobian (dense nz × (nz + nu)); the
    gaps are ``b_k = f_k − z_{k+1}`` (the affine term of the QP's dynamics), J's column-major blocks are
    hpipm's ``A_k`` then ``B_k``. Both come out stage after stage, as the driver reads them."""
    n = du_idx.shape[0]
    nz = z_idx.shape[1]
    w0 = ca.MX.sym("w0", grad.size1_in(0))
    par = ca.MX.sym("par", n_par)
    z = ca.reshape(w0[[int(i) for i in z_idx[:-1].ravel()]], nz, n)
    z_next = ca.reshape(w0[[int(i) for i in z_idx[1:].ravel()]], nz, n)
    du = ca.reshape(w0[[int(i) for i in du_idx.ravel()]], du_idx.shape[1], n)
    yaws = ca.transpose(par[yaw_offset : yaw_offset + n])
    f, jac = stage.map(n)(z, du, yaws)
    return ca.Function("flie_rti_qpdata", [w0, par], [ca.vec(f - z_next), ca.vec(jac), grad(w0, par)])


def source(qp_data: ca.Function) -> str:
    """The whole C file: CasADi's code for the QP data, then the hpipm driver."""
    cg = ca.CodeGenerator("flie_rti.c", {"with_header": False})
    cg.add(qp_data)
    return cg.dump() + _DRIVER


def _flags() -> tuple[str, ...]:
    lib = _casadi_lib_dir()
    return (*CFLAGS, f"-I{lib / 'include'}", f"-L{lib}", "-lhpipm", "-lblasfeo", "-lm", f"-Wl,-rpath,{lib}")


def library_path(src: str) -> Path:
    """The cache entry for this source, compiler command and the hpipm it links (CasADi's, by path)."""
    return native.library_path(src, "rti", _flags())


def warn_once(problem: str) -> None:
    """Log that the NMPC runs in process, once per process."""
    FALLBACK.warn(problem)


def build(src: str) -> Path | None:
    """The compiled library for ``src``, compiling it on a cache miss; None (one warning per process)
    when the compiler is missing or fails."""
    try:
        return native.build(src, "rti", _flags())
    except native.BuildError as exc:
        warn_once(str(exc))
        return None


class CompiledRti:
    """One RTI step in C: ``step(w_prev, par, w_new) -> (status, iterations)``. One per Nmpc."""

    def __init__(
        self,
        path: Path,
        *,
        horizon: int,
        n_par: int,
        src: np.ndarray,
        q_blocks: np.ndarray,
        r_blocks: np.ndarray,
        bounded_z: list[np.ndarray],
        bounded_du: list[np.ndarray],
        lbw: np.ndarray,
        ubw: np.ndarray,
        iter_max: int,
        tol_stat: float,
        tol_comp: float,
    ) -> None:
        self.path = path
        lib = ctypes.CDLL(str(path))
        vp, ip, dp = ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double)
        lib.rti_create.restype = vp
        lib.rti_create.argtypes = [
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ip,
            dp,
            dp,
            ip,
            ip,
            ip,
            ip,
            dp,
            dp,
            ctypes.c_int,
            ctypes.c_double,
            ctypes.c_double,
        ]
        lib.rti_solve.restype = ctypes.c_int
        lib.rti_solve.argtypes = [vp, vp, vp, vp, vp, ctypes.c_int]
        lib.rti_free.argtypes = [vp]
        lib.rti_free.restype = None

        def ints(a):
            return np.ascontiguousarray(a, dtype=np.intc)

        def dbls(a):
            return np.ascontiguousarray(a, dtype=float)

        nz, nu = q_blocks.shape[1], r_blocks.shape[1]
        keep = [
            ints(src),
            dbls(q_blocks),
            dbls(r_blocks),
            ints([len(b) for b in bounded_z]),
            ints(np.concatenate(bounded_z)),
            ints([len(b) for b in bounded_du]),
            ints(np.concatenate(bounded_du)),
            dbls(lbw),
            dbls(ubw),
        ]
        ptrs = [a.ctypes.data_as(ip if a.dtype == np.intc else dp) for a in keep]
        handle = lib.rti_create(
            horizon, nz, nu, n_par, *ptrs, int(iter_max), float(tol_stat), float(tol_comp)
        )
        if not handle:
            raise MemoryError("rti_create failed")
        self._lib, self._handle = lib, handle
        self._info = np.zeros(2, dtype=np.intc)
        self._solve = lib.rti_solve
        self._info_ptr = self._info.ctypes.data

    def step(self, w_prev: np.ndarray, par: np.ndarray, w_new: np.ndarray, warm: bool) -> tuple[int, int]:
        """Shift ``w_prev`` (float64, C-contiguous) one stage, solve the QP, write ``w0 + step`` into
        ``w_new``; ``warm`` starts hpipm from the previous QP's primal-dual solution shifted one stage
        (~1.4 instead of ~2.9 iterations). Returns hpipm's (status, iterations)."""
        self._solve(
            self._handle, w_prev.ctypes.data, par.ctypes.data, w_new.ctypes.data, self._info_ptr, warm
        )
        return int(self._info[0]), int(self._info[1])

    def __del__(self) -> None:
        if getattr(self, "_handle", None):
            self._lib.rti_free(self._handle)
            self._handle = None
