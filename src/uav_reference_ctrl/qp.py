"""QP correction c_a of the reference controller, solved with OSQP.

min 1/2 c^T H c  s.t.  lo <= G (u_r + c) + h <= hi  for every extreme point,
i.e. lo - G u_r - h <= G c <= hi - G u_r - h. The OSQP problem is set up once with a
dense pattern and updated in place every solve (warm-started). When it is infeasible,
a second, always-feasible problem with slack on every constraint gives the least-
violating correction, and the step is flagged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import scipy.sparse as sp

STATUS_INACTIVE = 0  # nothing near a limit: c_a = 0 without a solve
STATUS_SOLVED = 1
STATUS_RELAXED = 2  # infeasible: slack solution, flagged
STATUS_FAILED = 3  # solver gave up on both problems: c_a = 0, flagged
STATUS_SLOWED = 4  # governor: the candidate was scaled back towards the certified braking plan
STATUS_UNCERTIFIED = 5  # governor: no certified braking plan from this state (flagged, like RELAXED)
FAILED_STATUSES = (STATUS_RELAXED, STATUS_FAILED, STATUS_UNCERTIFIED)


def governor_failed(status: np.ndarray | int) -> np.ndarray | bool:
    """True where a step's correction broke the limits or had no certified way to stop."""
    return np.isin(status, FAILED_STATUSES)


def _dense_csc(rows: int, cols: int) -> sp.csc_matrix:
    """CSC matrix with every entry stored, so later updates may fill any entry."""
    import scipy.sparse as sp

    indptr = np.arange(0, rows * cols + 1, rows)
    indices = np.tile(np.arange(rows), cols)
    return sp.csc_matrix((np.ones(rows * cols), indices, indptr), shape=(rows, cols))


@dataclass
class QpResult:
    c_a: np.ndarray
    status: int
    iterations: int


class CorrectionQP:
    """Warm-started OSQP solver for a fixed number of constraint rows."""

    def __init__(self, weights: np.ndarray, n_rows: int, slack_weight: float = 1e4,
                 eps: float = 1e-7, max_iter: int = 4000, slack: bool = True):
        """slack False: no second problem; an unsolved QP gives OSQP's last iterate (or c_a = 0 when
        infeasible) flagged STATUS_RELAXED, for a caller that checks the result itself (the
        braking governor)."""
        import osqp  # imported here: only the virtual leader pays for OSQP and scipy.sparse
        import scipy.sparse as sp

        self._ok = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        self.n_rows = n_rows
        h = np.asarray(weights, dtype=float)
        settings = dict(verbose=False, eps_abs=eps, eps_rel=eps, polishing=False,
                        max_iter=max_iter, warm_starting=True)
        lo = -np.ones(n_rows)
        hi = np.ones(n_rows)
        self._main = osqp.OSQP()
        self._main.setup(P=sp.diags(h).tocsc(), q=np.zeros(6), A=_dense_csc(n_rows, 6),
                         l=lo, u=hi, **settings)
        # Slack problem: variables [c (6), s (n_rows)], lo <= G c + s <= hi.
        p_slack = sp.diags(np.concatenate([h, np.full(n_rows, slack_weight)])).tocsc()
        a_slack = sp.hstack([_dense_csc(n_rows, 6), sp.identity(n_rows)]).tocsc()
        self._slack_a = a_slack
        self._has_slack = slack
        self._max_iter_status = osqp.SolverStatus.OSQP_MAX_ITER_REACHED
        self._slack = osqp.OSQP()
        self._slack.setup(P=p_slack, q=np.zeros(6 + n_rows), A=a_slack, l=lo, u=hi, **settings)
        self._slack_data = a_slack.data.copy()
        # positions of G's entries inside the slack matrix's data (G block comes first per column)
        self._slack_g_pos = np.concatenate(
            [np.arange(a_slack.indptr[c], a_slack.indptr[c] + n_rows) for c in range(6)])

    def solve(self, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> QpResult:
        """Correction for G c in [lo, hi]; g (n_rows, 6).

        Talks to OSQP's compiled solver object directly: the Python wrapper's update()
        costs as much as the solve itself here (derivative caches, constant look-ups).
        """
        ax = g.ravel(order="F")
        main = self._main._solver
        main.update_data_vec(q=None, l=lo, u=hi)
        main.update_data_mat(P_x=None, P_i=None, A_x=ax, A_i=None)
        main.solve()
        status = main.info.status_val
        if status in self._ok:
            return QpResult(np.array(main.solution.x[:6]), STATUS_SOLVED, int(main.info.iter))
        if not self._has_slack:
            x = np.array(main.solution.x[:6]) if status == self._max_iter_status else np.zeros(6)
            return QpResult(x if np.all(np.isfinite(x)) else np.zeros(6), STATUS_RELAXED, int(main.info.iter))
        slack = self._slack._solver
        self._slack_data[self._slack_g_pos] = ax
        slack.update_data_vec(q=None, l=lo, u=hi)
        slack.update_data_mat(P_x=None, P_i=None, A_x=self._slack_data, A_i=None)
        slack.solve()
        status = slack.info.status_val
        if status in self._ok:
            return QpResult(np.array(slack.solution.x[:6]), STATUS_RELAXED, int(slack.info.iter))
        return QpResult(np.zeros(6), STATUS_FAILED, int(slack.info.iter))
