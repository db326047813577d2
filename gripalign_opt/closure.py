"""Form closure of four frictionless point contacts in the plane (paper Sec. VI).

Four unit inward normals ``n_k`` at contact points ``p_k`` hold a planar part in form
closure iff some strictly positive ``lam`` balances their wrenches, ``W @ lam = 0``, with
``W`` the 3 x 4 wrench matrix of :func:`wrench_matrix` *and* ``W`` has rank 3 (if the
rank is lower, a positive balance can exist while the part still has a free motion, e.g.
all four normals through one point leave the rotation about that point free).

Two independent tests are provided and are checked against each other in the tests:

* :func:`form_closure_minors`, the paper's O(1) test on the 3 x 3 minors of ``W``;
* :class:`ClosureLP`, Trinkle's linear programme ``max d  s.t.  W lam = 0, lam >= d,
  sum(lam) = 1`` (cvxpy + Clarabel), whose value ``d*`` is the *closure margin*:
  0 means no form closure, 0.25 is the most balanced grasp possible with four contacts.

Form closure says that no motion is free; it does not say that the jaws squeeze hard
enough.  :func:`lift_forces` adds the jaw force: the normal forces with which the four
tips hold the lifted part against gravity when each jaw pushes with a finite force
(formulations/form_closure.md, "Held when lifted").

Frame and units: points in mm in the (x, z) plane, torques counter-clockwise positive
(``a x b = a_x b_z - a_z b_x``, the same convention as :mod:`gripalign_opt.toppling`),
torque rows divided by the part's characteristic length (mm) so ``W`` is dimensionless.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import GripAlignError

__all__ = [
    "wrench_matrix",
    "signed_minors",
    "form_closure_minors",
    "normals_span",
    "lift_forces",
    "ClosureResult",
    "ClosureLP",
    "closure_margin",
]

_N_CONTACTS = 4
#: A tip force (part weights) at or below this is no force: the tip would leave the part.
LIFT_TOL = 1e-9


def _as_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GripAlignError(f"{name}: expected numbers with shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise GripAlignError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GripAlignError(f"{name}: must be finite, got {arr.tolist()}")
    return arr


def _as_wrench(W: Any) -> np.ndarray:
    return _as_array(W, (3, _N_CONTACTS), "W")


def wrench_matrix(points: Any, normals: Any, com: Any, char_length: float) -> np.ndarray:
    """Wrench matrix of four frictionless point contacts.

    Column ``k`` is the unit wrench of contact ``k``:
    ``(n_x, n_z, ((p_k - com) x n_k) / char_length)`` with the planar cross product
    ``a x b = a_x b_z - a_z b_x`` (counter-clockwise torque positive).

    Parameters
    ----------
    points : array_like, shape (4, 2), mm
        Contact points ``(x, z)``.
    normals : array_like, shape (4, 2)
        Inward normals (pointing into the part).  They are normalised here, because a
        normal of the wrong length would silently reweight the contact's wrench.
    com : array_like, shape (2,), mm
        Torque reference point, normally the part's centre of mass.  The form-closure
        verdict and margin do not depend on it: moving it adds multiples of the force rows
        to the torque row, which leaves the null space of ``W`` unchanged.
    char_length : float, mm
        Characteristic length (the part's largest COM-to-vertex distance), so that the
        torque row is dimensionless and comparable to the force rows.

    Returns
    -------
    ndarray, shape (3, 4), dimensionless

    Raises
    ------
    GripAlignError
        On wrong shapes, non-finite values, a zero normal or ``char_length <= 0``.

    Examples
    --------
    A force along +x applied one unit above the COM turns the part clockwise:

    >>> pts = [[0, 1], [1, 0], [0, -1], [-1, 0]]
    >>> nrm = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    >>> wrench_matrix(pts, nrm, com=[0, 0], char_length=1.0)[:, 0]
    array([ 1.,  0., -1.])
    """
    p = _as_array(points, (_N_CONTACTS, 2), "points")
    n = _as_array(normals, (_N_CONTACTS, 2), "normals")
    c = _as_array(com, (2,), "com")
    try:
        L = float(char_length)
    except (TypeError, ValueError):
        raise GripAlignError(f"char_length: expected a length in mm, got {char_length!r}") from None
    if not (math.isfinite(L) and L > 0.0):
        raise GripAlignError(f"char_length: must be a positive finite length in mm, got {L!r}")
    norms = np.hypot(n[:, 0], n[:, 1])
    if np.any(norms <= 0.0):
        k = int(np.argmin(norms))
        raise GripAlignError(f"normals[{k}]: must be a nonzero vector, got {n[k].tolist()}")
    n = n / norms[:, None]
    r = p - c
    torque = r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0]
    return np.vstack([n[:, 0], n[:, 1], torque / L])


def signed_minors(W: Any) -> np.ndarray:
    """Signed 3 x 3 minors ``lam_k = (-1)^k det(W without column k)``, ``k = 0..3``.

    The vector lies in the null space of ``W`` for every ``W`` (expanding the determinant
    of ``W`` with one of its own rows stacked on top gives ``W @ lam = 0``), and spans it
    when ``rank W = 3``.  The alternating sign matters: the paper's wording "all the
    minors have the same sign" is loose and is only right for the *signed* minors; the
    unsigned determinants of a form-closure grasp alternate in sign.

    Parameters
    ----------
    W : array_like, shape (..., 3, 4)
        Wrench matrices (any leading batch shape).

    Returns
    -------
    ndarray, shape (..., 4)
        In the units of ``W`` cubed (dimensionless for :func:`wrench_matrix` output).

    Examples
    --------
    Two antipodal pairs with offset lines of action (a form-closure grasp of a square):
    the plain determinants alternate in sign, the signed minors agree.

    >>> W = np.array([[-1., 0., 1., 0.], [0., -1., 0., 1.], [.5, -.5, .5, -.5]])
    >>> [round(float(np.linalg.det(np.delete(W, k, axis=1))), 6) for k in range(4)]
    [-1.0, 1.0, -1.0, 1.0]
    >>> lam = signed_minors(W)
    >>> lam
    array([-1., -1., -1., -1.])
    >>> np.allclose(W @ lam, 0)
    True
    """
    W = np.asarray(W, dtype=float)
    if W.ndim < 2 or W.shape[-2:] != (3, _N_CONTACTS):
        raise GripAlignError(f"W: expected shape (..., 3, 4), got {W.shape}")
    keep = [[j for j in range(_N_CONTACTS) if j != k] for k in range(_N_CONTACTS)]
    dets = np.stack([np.linalg.det(W[..., :, cols]) for cols in keep], axis=-1)
    return dets * np.array([1.0, -1.0, 1.0, -1.0])


def _has_rank3(lam: np.ndarray, W: np.ndarray, rtol: float) -> bool:
    # Compared with Hadamard's bound (no 3 x 3 minor exceeds the product of the row
    # norms), not with the largest minor: for rank < 3 every minor is rounding noise and
    # a relative test among them would be meaningless.  The bound scales exactly like the
    # minors under row scaling, so the verdict does not depend on char_length.
    norms = np.linalg.norm(W, axis=1)
    if np.any(norms == 0.0):
        return False
    # divided one norm at a time: the product can underflow for absurdly small rows
    return bool(np.max(np.abs(lam)) / norms[0] / norms[1] / norms[2] > rtol)


def form_closure_minors(W: Any, *, rtol: float = 1e-9) -> bool:
    """The paper's O(1) form-closure test on the signed minors of ``W``.

    Form closure holds iff all four signed minors ``lam`` (:func:`signed_minors`) are
    nonzero and share one sign.  Numerically, with ``s = sum(lam)``:

    * rank 3: ``max |lam_k| > rtol * prod_i ||W[i, :]||`` (Hadamard's bound on any
      3 x 3 minor, so the test is unchanged by scaling a row of ``W``);
    * nonzero and one sign: ``lam_k / s > rtol`` for every ``k``, i.e. the closed-form
      LP value ``min(lam / s)`` exceeds ``rtol``.  Measuring "zero" relative to
      ``sum(lam)`` rather than to the largest minor makes this the same threshold as the
      LP's ``tol`` in :class:`ClosureLP`, so the two tests agree up to solver accuracy.

    Parameters
    ----------
    W : array_like, shape (3, 4)
        Wrench matrix (:func:`wrench_matrix`).
    rtol : float, optional
        Relative threshold below which a minor counts as zero (default 1e-9).

    Returns
    -------
    bool

    Examples
    --------
    Two antipodal pairs with offset lines of action (a "cross" grasp of a square):

    >>> pts = [[1, 0.5], [0.5, 1], [-1, -0.5], [-0.5, -1]]
    >>> nrm = [[-1, 0], [0, -1], [1, 0], [0, 1]]
    >>> form_closure_minors(wrench_matrix(pts, nrm, [0, 0], 1.0))
    True

    Contacts at the side midpoints: all normals meet at the centre, so no closure.

    >>> pts = [[1, 0], [0, 1], [-1, 0], [0, -1]]
    >>> form_closure_minors(wrench_matrix(pts, nrm, [0, 0], 1.0))
    False
    """
    W = _as_wrench(W)
    lam = signed_minors(W)
    if not _has_rank3(lam, W, rtol):
        return False
    total = float(lam.sum())
    if total == 0.0:
        return False
    return bool(np.all(lam / total > rtol))


def normals_span(normals: Any, *, tol: float = 1e-9) -> bool:
    """Whether the unit contact normals positively span the plane (no closed half-plane
    holds them all): necessary for form closure wherever the contacts lie on their edges.

    If the largest circular gap between the normals' directions is at least pi, some
    translation ``v`` has ``v . n_k >= 0`` for every contact, so the part can slide free of
    all of them.  Only gaps beyond ``pi + tol`` (rad) count as that case; the boundary
    is left to the exact tests.

    Parameters
    ----------
    normals : array_like, shape (k, 2)
        Contact normals (any lengths > 0), e.g. inward edge normals.

    Examples
    --------
    Two opposite pairs of a rectangle span, three normals pointing into one half do not:

    >>> normals_span([[1, 0], [-1, 0], [0, 1], [0, -1]])
    True
    >>> normals_span([[1, 0], [0, 1], [-1, 0.1]])
    False
    """
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    ang = np.sort(np.arctan2(n[:, 1], n[:, 0]))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]]))
    return bool(gaps.max() <= math.pi + tol)


def lift_forces(W: Any, force_weights: float) -> np.ndarray:
    """Normal forces (part weights) of four frictionless tips holding the lifted part.

    Off the table the part hangs in the four tips: gravity (one part weight, down, at the
    COM) is balanced by the normal forces ``lam``, and each jaw pushes with
    ``force_weights`` part weights, the right jaw (tips A and B) toward -x::

        W @ lam = (0, 1, 0),    lam_A n_x,A + lam_B n_x,B = -force_weights

    (the left jaw's x force follows from the first row).  Four equations, four unknowns:
    in form closure ``W`` has rank 3 and a positive null vector, which the jaw row does not
    annihilate (A and B face the right jaw, n_x < 0), so ``lam`` is unique.  The part is
    held iff every ``lam_k > 0``; a negative one is a tip that would have to pull, and the
    part slides off it (formulations/form_closure.md, "Held when lifted").  Tip friction
    can only help; this is the frictionless case, the one form closure is about.

    Parameters
    ----------
    W : array_like, shape (..., 3, 4)
        Wrench matrices (:func:`wrench_matrix`), columns in the roles (A, A', B, B').
    force_weights : float
        Push of each jaw, in part weights (``Problem.jaw_force_weights``).

    Returns
    -------
    ndarray, shape (..., 4)
        ``lam`` in part weights; NaN where the system is singular (no form closure).

    Examples
    --------
    A diamond held at four points: a strong grip holds it, a weak one needs the upper
    tips to pull.

    >>> pts = [[0.7, -0.3], [-0.7, -0.3], [0.7, 0.3], [-0.7, 0.3]]   # A, A', B, B'
    >>> nrm = [[-1, 1], [1, 1], [-1, -1], [1, -1]]
    >>> W = wrench_matrix(pts, nrm, [0, 0], 1.0)
    >>> lift_forces(W, 10.0).round(3)
    array([7.425, 7.425, 6.718, 6.718])
    >>> lift_forces(W, 0.2).round(3)
    array([ 0.495,  0.495, -0.212, -0.212])
    """
    W = np.asarray(W, dtype=float)
    if W.shape[-2:] != (3, _N_CONTACTS):
        raise GripAlignError(f"W: expected wrench matrices of shape (..., 3, 4), got {W.shape}")
    F = float(force_weights)
    if not (math.isfinite(F) and F > 0):
        raise GripAlignError(f"force_weights: must be a finite number > 0, got {force_weights!r}")
    return _lift_solve(W, F)


def _lift_solve(W: np.ndarray, F: float) -> np.ndarray:
    """:func:`lift_forces` without the checks (the judge's and the sampler's batches)."""
    M = np.zeros(W.shape[:-2] + (4, 4))
    M[..., :3, :] = W
    M[..., 3, 0], M[..., 3, 2] = W[..., 0, 0], W[..., 0, 2]
    rhs = np.zeros(W.shape[:-2] + (4, 1))
    rhs[..., 1, 0], rhs[..., 3, 0] = 1.0, -F
    det = np.linalg.det(M)
    scale = np.prod(np.linalg.norm(M, axis=-1), axis=-1)
    bad = ~(np.abs(det) > 1e-12 * scale)
    M[bad] = np.eye(4)
    lam = np.linalg.solve(M, rhs)[..., 0]
    lam[bad] = np.nan
    return lam


def _row_space_basis(W: np.ndarray, cut: float) -> np.ndarray:
    """Orthonormal rows spanning the row space of ``W`` (3 x 4, zero rows padded).

    ``W lam = 0`` and ``basis lam = 0`` have the same solutions, but the LP's feasibility
    tolerance acts on the residual: with the raw rows, moving the torque reference far
    from the contacts (or a tiny char_length) makes one row dominate, and the solver then
    accepts a balance that is off by 1e-10 times that row, enough to report closure for
    a set whose exact balance has a zero entry.  Rows are first scaled to unit norm so a
    legitimately small row is not mistaken for a rank drop; singular values below
    ``cut`` times the largest are dropped (W has rank < 3 numerically).
    """
    norms = np.linalg.norm(W, axis=1, keepdims=True)
    Wn = np.divide(W, norms, out=np.zeros_like(W), where=norms > 0)
    _, S, Vt = np.linalg.svd(Wn, full_matrices=False)
    keep = S > cut * S[0] if S[0] > 0 else np.zeros(S.shape, dtype=bool)
    return Vt * keep[:, None]


@dataclass(frozen=True, eq=False)  # eq=False: == on an ndarray field is ambiguous
class ClosureResult:
    """Outcome of one form-closure LP solve (:meth:`ClosureLP.solve`).

    Attributes
    ----------
    status : str
        cvxpy status string (``"optimal"``, ``"infeasible"``, ...) or
        ``"solver_error"`` when the solver raised.
    success : bool
        True iff the solver reached ``"optimal"``.
    margin : float
        The raw LP value ``d*`` (dimensionless; may be negative or, for rank-deficient
        ``W``, positive without form closure).  ``nan`` when no value is available
        (infeasible LP or solver failure); for ``"optimal_inaccurate"`` the value is
        reported but ``success`` is False.
    lam : ndarray, shape (4,), or None
        Optimal contact force magnitudes, normalised to ``sum(lam) = 1`` (unique when
        ``rank W = 3``, one of many optima otherwise).
    form_closure : bool
        ``rank W == 3`` (some signed minor nonzero) and ``success`` and ``d* > tol``.
    solve_time : float, s
        Wall-clock time of the cvxpy solve call.
    """

    status: str
    success: bool
    margin: float
    lam: np.ndarray | None = field(repr=False)
    form_closure: bool
    solve_time: float


class ClosureLP:
    """Trinkle's form-closure LP, built once and re-solved for each wrench matrix.

    ``maximize d  subject to  W @ lam == 0,  lam >= d,  sum(lam) == 1``, with ``W`` a
    ``cp.Parameter((3, 4))`` so the problem is DPP and cvxpy compiles it only once.

    With ``rank W = 3`` the null space is one-dimensional and the LP has a single feasible
    ``lam`` (the signed minors scaled to sum 1), so ``d* = min(lam / sum(lam))`` for
    ``lam`` = :func:`signed_minors`.  With lower rank the LP can be positive although the
    part is free to move (four concurrent normals give ``d* = 0.25`` for the square), which
    is why :attr:`ClosureResult.form_closure` also requires rank 3.

    The parameter is given an orthonormal basis of the row space of ``W`` (same null
    space, so the same LP value) rather than ``W`` itself, so that the solver's
    feasibility tolerance means the same thing whatever the torque reference point and
    char_length; see ``_row_space_basis``.

    Parameters
    ----------
    tol : float, optional
        ``d*`` must exceed this for form closure (default 1e-9; keep it equal to the
        ``rtol`` of :func:`form_closure_minors` for the two tests to agree).
    rtol : float, optional
        Relative threshold of the rank test, as in :func:`form_closure_minors`.
    solver_options : dict, optional
        Extra keyword arguments for Clarabel.  The defaults tighten Clarabel's gap and
        feasibility tolerances from 1e-8 to 1e-10, since a grasp with one zero minor has
        ``d* = 0`` exactly and must not be reported as closure by solver slack.

    Notes
    -----
    Not thread-safe: the parameter value is shared state.  Use one instance per thread.
    """

    _DEFAULT_SOLVER_OPTIONS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}

    def __init__(self, *, tol: float = 1e-9, rtol: float = 1e-9,
                 solver_options: dict[str, Any] | None = None) -> None:
        import cvxpy as cp  # imported here: cvxpy takes about a second to import

        self._cp = cp
        self.tol = float(tol)
        self.rtol = float(rtol)
        self.solver_options = dict(self._DEFAULT_SOLVER_OPTIONS if solver_options is None
                                   else solver_options)
        self.W = cp.Parameter((3, _N_CONTACTS), name="W")
        self.lam = cp.Variable(_N_CONTACTS, name="lam")
        self.d = cp.Variable(name="d")
        constraints = [self.W @ self.lam == 0, self.lam >= self.d, cp.sum(self.lam) == 1]
        self.problem = cp.Problem(cp.Maximize(self.d), constraints)
        if not self.problem.is_dpp():  # pragma: no cover - guards a future edit
            raise RuntimeError("ClosureLP: the problem is not DPP; it would recompile per solve")

    def solve(self, W: Any) -> ClosureResult:
        """Solve the LP for one wrench matrix.

        Parameters
        ----------
        W : array_like, shape (3, 4)
            Wrench matrix (:func:`wrench_matrix`).

        Returns
        -------
        ClosureResult
            Never raises for a finite ``W``: infeasibility and solver failure are reported
            in ``status`` with ``success=False``, ``margin=nan``, ``form_closure=False``.
        """
        cp = self._cp
        W = _as_wrench(W)
        # With unit rows, ||signed minors||_2 = s0 s1 s2 <= 3 s2 (Cauchy-Binet), so a
        # singular value cut at rtol/10 only drops rows that the rank test rejects anyway.
        self.W.value = _row_space_basis(W, cut=self.rtol / 10.0)
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=cp.CLARABEL, **self.solver_options)
            status = str(self.problem.status)
        except cp.error.SolverError:
            status = "solver_error"
        solve_time = time.perf_counter() - t0
        success = status == cp.OPTIMAL
        d_val = self.d.value if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else None
        margin = float(d_val) if d_val is not None else math.nan
        lam = (np.array(self.lam.value, dtype=float)
               if d_val is not None and self.lam.value is not None else None)
        rank3 = _has_rank3(signed_minors(W), W, self.rtol)
        form_closure = bool(success and rank3 and margin > self.tol)
        return ClosureResult(status=status, success=success, margin=margin, lam=lam,
                             form_closure=form_closure, solve_time=solve_time)


_default_lp: ClosureLP | None = None


def _get_default_lp() -> ClosureLP:
    global _default_lp
    if _default_lp is None:
        _default_lp = ClosureLP()
    return _default_lp


def closure_margin(W: Any, *, lp: ClosureLP | None = None) -> float:
    """Form-closure margin: the LP value ``d*`` if form closure holds, else 0.0.

    Dimensionless, in ``[0, 0.25]``: 0 means no form closure, 0.25 means all four contact
    forces are equal in the balancing combination (the most balanced grasp possible).

    Parameters
    ----------
    W : array_like, shape (3, 4)
        Wrench matrix (:func:`wrench_matrix`).
    lp : ClosureLP, optional
        LP to solve with; by default one module-level instance, built on first use, so
        repeated calls do not rebuild the cvxpy problem.

    Returns
    -------
    float

    Examples
    --------
    >>> pts = [[1, 0.5], [0.5, 1], [-1, -0.5], [-0.5, -1]]
    >>> nrm = [[-1, 0], [0, -1], [1, 0], [0, 1]]
    >>> round(closure_margin(wrench_matrix(pts, nrm, [0, 0], 1.0)), 6)
    0.25
    """
    result = (lp if lp is not None else _get_default_lp()).solve(W)
    return result.margin if result.form_closure else 0.0
