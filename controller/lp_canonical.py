"""A DPP CVXPY linear program taken to its canonical data once, then solved directly by DAQP.

CVXPY compiles a DPP problem to a parametrized cone program whose data are affine in the
parameters (its own tensor ``T``, kept in ``param_prob``):

    vec([A | b]) = T_A theta,   [c; d] = T_q theta,   theta = (parameters flattened, 1)
    canonical LP:  minimize c' x  subject to  A x + b in K,  K = zero cone x nonnegative orthant

so a step costs one scatter for the data (compiled: controller.lp_kernels) and one DAQP solve
(dual active set, its proximal-point mode for an LP), instead of CVXPY's per-solve preparation
and unpacking (~70 % of a 1.4-ms ``problem.solve()`` here). DAQP gets the rows two-sided,
bl <= A x <= bu: a row that is another's exact negative is folded into it (the limiter's
|rates0 + V eps| <= L: 129 rows -> 69), which is the same LP in fewer rows. The problem itself stays posed in CVXPY: the
same ``problem.solve()`` is the reference (tests/test_lp_direct.py) and the fallback when
DAQP gives no verdict. Variable values are read at their canonical columns.

``presolve=True`` (built for the limiter's 60-row least-violation LP: 63 columns, 186 rows, ~0.4 ms in DAQP;
unused by the limiter since its fallback keeps the first step's 3 rows, session 10; tested on random LPs):
rows that cannot be active within the bounds set by the singleton rows are dropped and the
columns then left alone (slacks) fixed, DAQP solves the rest (~16 slacks), and the point must
satisfy every row of the full LP, else the full LP is solved (``_solve_presolved``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cvxpy as cp
import daqp
import numpy as np

from controller import lp_kernels

DAQP_OPTIMAL, DAQP_INFEASIBLE = 1, -1
FEASIBILITY_TOL = 1e-6  # (DAQP primal_tol) accept DAQP's point only if no canonical row is violated by more than this
_INF = 1e30  # DAQP's "no bound"
DAQP_SETTINGS: dict = {}  # DAQP defaults (primal_tol 1e-6); a tighter primal_tol stalled near-degenerate refinements


class CanonicalFormError(ValueError):
    """The problem is not a linear program in the zero and nonnegative cones."""


@dataclass(frozen=True)
class DirectSolution:
    """verdict: "optimal", "infeasible" or "no verdict: <why>" (then values is None).
    values: {variable: value (shaped)} when optimal. exitflag, iterations: DAQP's."""

    verdict: str
    values: dict | None
    exitflag: int
    iterations: int


class CanonicalLP:
    """``solve(values)`` with one value per parameter, in the order given at construction."""

    def __init__(self, problem: cp.Problem, parameters: Sequence[cp.Parameter], variables: Sequence[cp.Variable],
                 presolve: bool = False):
        if not problem.is_dcp(dpp=True):
            raise CanonicalFormError("problem is not DPP")
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        prog = data[cp.settings.PARAM_PROB]
        dims = prog.cone_dims
        if dims.soc or dims.psd or dims.exp or dims.p3d or getattr(dims, "pnd", None) or prog.P is not None \
                and prog.P.nnz:
            raise CanonicalFormError("problem has cones other than zero/nonnegative or a quadratic objective")
        self.n = prog.x.size
        self.m = dims.zero + dims.nonneg
        self.n_eq = dims.zero
        m, n = self.m, self.n
        if prog.A.shape[0] != m * (n + 1):
            raise CanonicalFormError(f"unexpected tensor shape {prog.A.shape} for {m} rows, {n} columns")
        # CVXPY's tensor rows index vec([A | b]) column-major; re-index them straight into
        # [G row-major | h] with G = -A, h = b (A x + b >= 0 <=> -A x <= b), c after them
        ta, tq = prog.A.tocoo(), prog.q.tocoo()
        row, col = ta.row % m, ta.row // m
        target = np.where(col < n, row * n + col, m * n + row)
        sign = np.where(col < n, -1.0, 1.0)
        keep_q = tq.row < n  # drop the objective's constant d
        self._target = np.concatenate([target, m * n + m + tq.row[keep_q]]).astype(np.intp)
        self._coef = np.concatenate([sign * ta.data, tq.data[keep_q]])
        self._source = np.concatenate([ta.col, tq.col[keep_q]]).astype(np.intp)
        self._size = m * n + m + n
        ids = set(prog.param_id_to_col) - {-1}
        if ids != {p.id for p in parameters}:
            raise CanonicalFormError("the parameters given are not exactly the problem's")
        # theta: the values given, each raveled in C order (no per-step transposition), then 1.0;
        # CVXPY's tensor columns are its own column-major parameter vector: re-index them here
        self._slots, column_to_theta, start = [], np.empty(prog.total_param_size + 1, dtype=np.intp), 0
        for p in parameters:
            col = prog.param_id_to_col[p.id]
            local_f = np.arange(p.size)
            local_c = np.ravel_multi_index(np.unravel_index(local_f, p.shape, order="F"), p.shape, order="C") \
                if p.ndim > 1 else local_f
            column_to_theta[col + local_f] = start + local_c
            self._slots.append((slice(start, start + p.size), p.shape))
            start += p.size
        column_to_theta[prog.total_param_size] = start  # the constant column
        self._theta = np.zeros(start + 1)
        self._theta[-1] = 1.0
        self._source = column_to_theta[self._source]
        missing = [v.name() for v in variables if v.id not in prog.var_id_to_col]
        if missing:  # e.g. a Variable(nonneg=True): CVXPY substitutes it; pose the attribute as a constraint
            raise CanonicalFormError(f"variables {missing} have no canonical column")
        self._columns = [(v, slice(prog.var_id_to_col[v.id], prog.var_id_to_col[v.id] + v.size), v.ndim == 1)
                         for v in variables]
        self._blower = np.full(self.m, -_INF)  # DAQP reads it (checked unchanged in the tests); equalities: h
        self._sense = np.zeros(self.m, dtype=np.int32)
        self._sense[:self.n_eq] = 5  # DAQP: equality
        self.presolve = presolve
        self.presolve_misses = 0  # presolved points that failed the full problem's rows: solved in full instead
        if presolve:
            if self.n_eq:
                raise CanonicalFormError("presolve is for inequality-only LPs")
            in_g = target < m * n  # tensor entries of G (target: the A part's flat indices, before c)
            pattern = np.zeros(m * n, dtype=bool)
            pattern[target[in_g]] = True
            self._pattern = pattern.reshape(m, n)
            count = self._pattern.sum(axis=1)
            self._single_rows = np.flatnonzero(count == 1)
            self._single_cols = self._pattern[self._single_rows].argmax(axis=1)
            self._multi = count > 1
        else:
            self._two_sided_map()

    def _two_sided_map(self) -> None:
        """The canonical rows as DAQP's two-sided rows, bl <= A x <= bu: an inequality row whose G
        part is exactly the negative of another's (|rates0 + V eps| <= L gives 60 such pairs) is
        folded into it (bl = -h of the mirror), the others get bl = -inf; equality rows bl = bu = h.
        Same LP, half the rows for DAQP. The data map is re-targeted once: one scatter per step."""
        m, n = self.m, self.n
        rows = {}
        for k in np.flatnonzero(self._target < m * n):
            row, col = divmod(int(self._target[k]), n)
            rows.setdefault(row, []).append((col, int(self._source[k]), float(self._coef[k])))
        key = {i: tuple(sorted(e)) for i, e in rows.items()}
        waiting, partner = {}, {}
        for i in range(self.n_eq, m):
            if i not in key:
                continue
            mirror = tuple(sorted((col, src, -coef) for col, src, coef in key[i]))
            j = waiting.get(mirror)
            if j is not None and waiting[mirror] is not None:
                partner[j] = i
                del waiting[mirror]
            else:
                waiting.setdefault(key[i], i)
        second = set(partner.values())
        kept = [i for i in range(m) if i not in second]
        where = {i: r for r, i in enumerate(kept)}
        where.update({j: where[i] for i, j in partner.items()})
        m2 = self.m2 = len(kept)
        target, source, coef = [], [], []
        for k in range(self._target.size):
            t, src, cf = int(self._target[k]), int(self._source[k]), float(self._coef[k])
            if t < m * n:  # G entry
                row, col = divmod(t, n)
                if row in second:
                    continue
                target.append(where[row] * n + col)
            elif t < m * n + m:  # h entry: bu of a kept row, -bl of a mirror, both for an equality
                row = t - m * n
                if row in second:
                    target.append(m2 * n + m2 + where[row])
                    cf = -cf
                else:
                    target.append(m2 * n + where[row])
                    if row < self.n_eq:
                        target.append(m2 * n + m2 + where[row])
                        source.append(src)
                        coef.append(cf)
            else:  # c entry
                target.append(m2 * n + 2 * m2 + (t - m * n - m))
            source.append(src)
            coef.append(cf)
        const = self._theta.size - 1
        for i in kept[self.n_eq:]:
            if i not in partner:  # one-sided: bl = -inf
                target.append(m2 * n + m2 + where[i])
                source.append(const)
                coef.append(-_INF)
        self._target2 = np.asarray(target, dtype=np.intp)
        self._source2 = np.asarray(source, dtype=np.intp)
        self._coef2 = np.asarray(coef, dtype=float)
        self._size2 = m2 * n + 2 * m2 + n
        self._sense2 = np.zeros(m2, dtype=np.int32)
        self._sense2[:self.n_eq] = 5

    def data_two_sided(self, values: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(c (n,), A (m2, n), bu (m2,), bl (m2,)): the canonical LP as min c'x s.t. bl <= A x <= bu
        (``_two_sided_map``; not for presolve=True)."""
        self._fill_theta(values)
        flat = np.empty(self._size2)
        lp_kernels.scatter(self._theta, self._source2, self._coef2, self._target2, flat)
        m2, n = self.m2, self.n
        return flat[m2 * n + 2 * m2:], flat[:m2 * n].reshape(m2, n), flat[m2 * n:m2 * n + m2], \
            flat[m2 * n + m2:m2 * n + 2 * m2]

    def _fill_theta(self, values: Sequence[np.ndarray]) -> np.ndarray:
        theta = self._theta
        for (sl, shape), value in zip(self._slots, values):
            if value.shape != shape:
                raise ValueError(f"parameter value of shape {value.shape}, expected {shape}")
            theta[sl] = value.ravel()
        return theta

    def data(self, values: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c (n,), G (m, n), h (m,)) of the canonical LP min c'x s.t. G x <= h (first n_eq rows ==).
        values: ndarrays, one per parameter in the constructor's order, of the parameters' shapes."""
        theta = self._fill_theta(values)
        flat = np.empty(self._size)
        lp_kernels.scatter(theta, self._source, self._coef, self._target, flat)
        m, n = self.m, self.n
        return flat[m * n + m:], flat[:m * n].reshape(m, n), flat[m * n:m * n + m]

    def solve(self, values: Sequence[np.ndarray]) -> DirectSolution:
        verdict, x, flag, iterations = self.solve_point(values)
        if verdict != "optimal":
            return DirectSolution(verdict, None, flag, iterations)
        values_out = {v: x[sl] if flat else x[sl].reshape(v.shape, order="F") for v, sl, flat in self._columns}
        return DirectSolution("optimal", values_out, flag, iterations)

    def slices(self, variables: Sequence[cp.Variable]) -> list[slice]:
        """Where 1-D variables sit in ``solve_point``'s x (the hot path reads them there)."""
        where = {v.id: (sl, flat) for v, sl, flat in self._columns}
        if not all(v.id in where and where[v.id][1] for v in variables):
            raise CanonicalFormError("slices: only 1-D variables given at construction")
        return [where[v.id][0] for v in variables]

    def solve_point(self, values: Sequence[np.ndarray]) -> tuple[str, np.ndarray | None, int, int]:
        """(verdict as in DirectSolution, canonical x when optimal, DAQP's exit flag, iterations)."""
        if not self.presolve:
            c, a, bu, bl = self.data_two_sided(values)
            x, _, flag, info = daqp.solve(None, c, a, bu, bl, self._sense2, **DAQP_SETTINGS)
            if flag == DAQP_OPTIMAL:
                excess = lp_kernels.max_excess_two_sided(a, x, bu, bl) if self.m2 else (
                    0.0 if math.isfinite(float(x.sum())) else math.nan)
                if not excess <= FEASIBILITY_TOL:
                    finite_bl = bl[bl > -_INF]
                    scale = max(float(np.abs(bu).max(initial=0.0)), float(np.abs(finite_bl).max(initial=0.0)))
                    if not excess <= FEASIBILITY_TOL * max(1.0, scale):  # (NaN: refused)
                        return f"no verdict: DAQP point violates a row by {excess:.3g}", None, flag, info["iterations"]
                return "optimal", x, flag, info["iterations"]
            return self._verdict(x, flag, info["iterations"], None, None)
        c, g, h = self.data(values)
        found = self._solve_presolved(c, g, h)
        if found is not None:
            return found
        x, _, flag, info = daqp.solve(None, c, g, h, self._blower, self._sense, **DAQP_SETTINGS)
        return self._verdict(x, flag, info["iterations"], g, h)

    def _verdict(self, x, flag: int, iterations: int, g, h) -> tuple[str, np.ndarray | None, int, int]:
        """DAQP's answer, its point checked against every row of G x <= h."""
        if flag == DAQP_INFEASIBLE:
            return "infeasible", None, flag, iterations
        if flag != DAQP_OPTIMAL:
            return f"no verdict: DAQP exit flag {flag}", None, flag, iterations
        if self.m:
            excess = lp_kernels.max_excess(g, x, h)  # NaN when x (or a row's value) is not finite
        else:
            excess = 0.0 if math.isfinite(float(x.sum())) else math.nan
        if not excess <= FEASIBILITY_TOL:
            scale = float(np.abs(h).max()) if self.m else 1.0
            if not excess <= FEASIBILITY_TOL * max(1.0, scale):  # (NaN: refused)
                return f"no verdict: DAQP point violates a row by {excess:.3g}", None, flag, iterations
        return "optimal", x, flag, iterations

    def _solve_presolved(self, c, g, h) -> tuple[str, np.ndarray | None, int, int] | None:
        """Solve a smaller LP with the same optimum, or None (then the caller solves in full).

        1. bounds lo <= x <= hi from the singleton rows (one structural nonzero);
        2. drop every other row that cannot be active within those bounds (max over the box of
           G_i x < h_i): a relaxation, so its optimum is the original's if it satisfies every row;
        3. a column left only in its singleton rows is then separable: fixed at the bound its cost
           points to (c_j > 0: lo_j; c_j < 0: hi_j; c_j = 0: either finite one), with those rows;
        4. DAQP on what is left; its point, completed with the fixed values, must satisfy every row
           of the full LP (``_verdict``), else None. Infeasible reduced => the full LP is infeasible
           (the fixed values satisfy their own rows and no other)."""
        n = self.n
        rows, cols = self._single_rows, self._single_cols
        a = g[rows, cols]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = h[rows] / a
        lo, hi = np.full(n, -_INF), np.full(n, _INF)
        np.maximum.at(lo, cols[a < 0.0], bound[a < 0.0])
        np.minimum.at(hi, cols[a > 0.0], bound[a > 0.0])
        activity = np.maximum(g * lo, g * hi).sum(axis=1)  # |entries| << 1e278: no overflow at +-1e30
        kept_multi = self._multi & ~(activity < h)
        used = self._pattern[kept_multi].any(axis=0)
        value = np.where(c > 0.0, lo, np.where(c < 0.0, hi, np.where(lo > -_INF, lo, hi)))
        fixed = ~used & (np.abs(value) < _INF)
        if not fixed.any() and kept_multi.sum() == self._multi.sum():
            return None  # nothing to remove: the full solve
        x_fixed = np.where(fixed, value, 0.0)
        keep_rows = kept_multi.copy()
        keep_rows[rows] = ~fixed[cols]  # singleton rows of the columns still free
        keep_cols = ~fixed
        x = x_fixed
        flag, iterations = DAQP_OPTIMAL, 0
        if keep_cols.any():  # (else every column is fixed: nothing left to solve)
            g_r = g[keep_rows][:, keep_cols]
            h_r = h[keep_rows] - g[keep_rows] @ x_fixed
            m_r = h_r.size
            x_r, _, flag, info = daqp.solve(None, np.ascontiguousarray(c[keep_cols]), g_r, h_r, self._blower[:m_r],
                                            self._sense[:m_r], **DAQP_SETTINGS)
            iterations = info["iterations"]
            if flag == DAQP_INFEASIBLE:
                return "infeasible", None, flag, iterations
            if flag != DAQP_OPTIMAL:
                return None
            x[keep_cols] = x_r
        found = self._verdict(x, flag, iterations, g, h)
        if found[0] != "optimal":
            self.presolve_misses += 1
            return None
        return found
