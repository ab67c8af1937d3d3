"""The paper's dispatch LP, problem (opt2), and its robust form (robust_mpc_conv, Theorem 1).

Pure numpy and cvxpy; nothing here knows about SUMO. Glossary (the paper's symbols, Table I):

    N            vacant taxis; n regions; T horizon steps (slots of length t2)
    X^k (N, n)   dispatch matrix of step k, relaxed to [0, 1]; row i is taxi i's region mix
    d^k (N,)     idle distance of each taxi in step k
    P0 (N, 2)    current taxi positions; W (N, n, 2): W[i, j] is taxi i's station in region j
    r^k (n,)     predicted requests per region in step k; R^k = sum_j r^k_j
    C^k (n, n)   mobility: C^k[j, l] = probability that a vacant taxi in region j at the start of
                 step k ends it in region l (rows sum to 1)
    alpha^k      the largest distance a taxi may be sent in step k (one per step or per taxi)
    beta^k       weight of idle distance against the supply-demand mismatch
    R1, R2, Rt   robust form: each r^k_j lies in [R1^k_j, R2^k_j], region by region (a box, the
                 paper's (r_jk_uncertainty)); the shares are taken against the approximate
                 total Rt^k fixed on the denominator, so a worst case's shares need not sum to 1

Arrays are 0-based: step k = 1..T of the paper is index k - 1, so ``C[0]`` is C^1, which links
X^1 to X^2. Lengths may be in any unit (the controller uses metres); beta is per that unit.

Problem (opt2):

    min  sum_k ( || 1'X^k / N - r^k / R^k ||_1 + beta^k sum_i d^k_i )          (J_E + beta J_D)
    s.t. d^1_i >= || P0_i - X^1_i W_i ||_1
         d^k_i >= || X^{k-1}_i C^{k-1} W_i - X^k_i W_i ||_1                    k = 2..T
         d^k <= alpha^k,   X^k 1 = 1,   X^k >= 0

Robust form (Theorem 1): r^k / R^k is replaced by the interval [R1^k, R2^k] / Rt^k and the
mismatch of region j by a slack t^k_j >= max(|x - lo|, |x - hi|) with x = 1'X^k_j / N. The
paper writes four inequalities; for lo <= hi the two ``t >= x - lo`` and ``t >= hi - x``
already imply the other two, so two are used. The nominal problem is the robust one with
lo = hi = r^k / R^k, so both share one compiled problem.

How the LP is laid out for speed (measured in benchmarks/rhc_solve.py):

- The 2-D Manhattan norm is ``|a_x| + |a_y| = max(|a_x + a_y|, |a_x - a_y|)``, so positions are
  kept in the rotated coordinates s = x + y and q = x - y, one auxiliary variable each per taxi
  and step, and every distance constraint is four rows of three entries.
- X <= 1 is implied by X >= 0 and X 1 = 1 and is left out. C^{k-1} W_i is precomputed per taxi.
- Per-taxi parameters are split into blocks of rows: cvxpy's compile time grows with the square
  of the size of a parameter that multiplies a variable (8.6 s for one (500, 16) block against
  0.9 s in blocks of 100 rows; at n = 36, 4.7 s in blocks of 100 rows against 1.0 s in 25).
- Column sums 1'X^k go through partial sums per chunk into one share variable per region,
  so no constraint row holds all N taxis twice; this alone took a re-solve at N=500, n=16, T=4
  from 3.6 s to 1.8 s (Clarabel's ordering makes heavy fill from the long rows).
- Coordinates are centred and scaled to about unit size (the objective is unchanged: d / L with
  beta L), which halved Clarabel's iterations (86 to 45) on coordinates in metres.
"""

from __future__ import annotations

import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rhcsumo.config.limits import MAX_FLOW_ARCS
from rhcsumo.errors import InstanceError
from rhcsumo.files import npz_shapes

# Rows of C must sum to 1 within this tolerance.
STOCHASTIC_TOL = 1e-6
# The largest magnitude of any value: beyond it the solver's tolerances lose their meaning.
MAX_MAGNITUDE = 1e12


# --------------------------------------------------------------------------- instance


@dataclass(frozen=True)
class Instance:
    """One dispatch problem. Construct it with :func:`make_instance`, which validates."""

    P0: np.ndarray  # (N, 2)
    W: np.ndarray  # (N, n, 2)
    r: np.ndarray  # (T, n)
    C: np.ndarray  # (T - 1, n, n)
    alpha: np.ndarray  # (T, N)
    beta: np.ndarray  # (T,)
    R1: np.ndarray | None = None  # (T, n)
    R2: np.ndarray | None = None  # (T, n)
    Rtilde: np.ndarray | None = None  # (T,)

    @property
    def N(self) -> int:
        return self.P0.shape[0]

    @property
    def n(self) -> int:
        return self.W.shape[1]

    @property
    def T(self) -> int:
        return self.r.shape[0]

    @property
    def robust(self) -> bool:
        return self.R1 is not None

    @property
    def sizes(self) -> str:
        kind = "robust" if self.robust else "nominal"
        return f"N={self.N} vacant taxis, n={self.n} regions, T={self.T} steps, {kind}"

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """The interval [lo, hi] (each (T, n)) that each region's share of taxis is held to."""
        if self.robust:
            assert self.R2 is not None and self.Rtilde is not None
            return self.R1 / self.Rtilde[:, None], self.R2 / self.Rtilde[:, None]
        share = self.r / self.r.sum(axis=1, keepdims=True)
        return share, share


INSTANCE_ARRAYS = ("P0", "W", "r", "C", "alpha", "beta")
ROBUST_ARRAYS = ("R1", "R2", "Rtilde")


def _array(name: str, value: object, ndim: int) -> np.ndarray:
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InstanceError(f"{name} must be numeric ({exc})") from None
    if raw.dtype.kind not in "biuf":  # complex, text, objects, dates: not silently converted
        raise InstanceError(f"{name} must hold real numbers (got {raw.dtype} values)")
    arr = raw.astype(float)
    if arr.ndim != ndim:
        raise InstanceError(f"{name} must have {ndim} dimensions (got shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InstanceError(f"{name} contains NaN or infinite values (first at index {list(bad)})")
    if arr.size and np.abs(arr).max() > MAX_MAGNITUDE:
        raise InstanceError(
            f"{name} holds {np.abs(arr).max():.3g}, beyond the largest magnitude "
            f"{MAX_MAGNITUDE:g}; rescale the instance (lengths in km instead of m, say)"
        )
    return arr


def _expect_shape(name: str, arr: np.ndarray, shape: tuple[int, ...], meaning: str) -> None:
    if arr.shape != shape:
        raise InstanceError(f"{name} must have shape {shape} ({meaning}); got {arr.shape}")


def make_instance(
    P0: object,
    W: object,
    r: object,
    C: object,
    alpha: object,
    beta: object,
    R1: object | None = None,
    R2: object | None = None,
    Rtilde: object | None = None,
) -> Instance:
    """Validate and normalise the arrays of one problem; raise :class:`InstanceError` if bad.

    ``alpha`` may be (T,) (one bound per step) or (T, N) (per taxi); it is stored as (T, N).
    ``C`` may be omitted (``None``) when T = 1. Give all of R1, R2, Rtilde for the robust form.
    """
    p0 = _array("P0", P0, 2)
    w = _array("W", W, 3)
    big_n = p0.shape[0]
    if big_n < 1 or p0.shape[1] != 2:
        raise InstanceError(f"P0 must have shape (N, 2) with N >= 1 vacant taxis; got {p0.shape}")
    if w.shape[0] != big_n or w.shape[2] != 2 or w.shape[1] < 1:
        raise InstanceError(
            f"W must have shape (N, n, 2) = ({big_n}, n, 2) with n >= 1 regions; got {w.shape}"
        )
    n = w.shape[1]
    rr = _array("r", r, 2)
    if big_n * n > MAX_FLOW_ARCS:
        raise InstanceError(
            f"N x n = {big_n:,} x {n:,} taxi-region pairs, more than the limit of {MAX_FLOW_ARCS:,}"
        )
    if rr.shape[0] < 1:
        raise InstanceError("r must have at least one step (shape (T, n) with T >= 1)")
    steps = rr.shape[0]
    _expect_shape("r", rr, (steps, n), "T steps x n regions")
    if steps == 1 and (C is None or np.size(C) == 0):
        c = np.zeros((0, n, n))
    elif C is None:
        raise InstanceError(f"C is required when T > 1 (T = {steps})")
    else:
        c = _array("C", C, 3)
    _expect_shape("C", c, (steps - 1, n, n), "T-1 mobility matrices, C[0] is C^1")
    if np.any(c < 0):
        raise InstanceError("C has negative entries (it holds transition probabilities)")
    row_sums = c.sum(axis=2)
    if c.size and np.max(np.abs(row_sums - 1.0)) > STOCHASTIC_TOL:
        k, j = np.unravel_index(np.argmax(np.abs(row_sums - 1.0)), row_sums.shape)
        raise InstanceError(
            f"rows of C must sum to 1: row {j} of C[{k}] (C^{k + 1}) sums to {row_sums[k, j]:.6g}"
        )
    a = np.asarray(alpha)
    if a.ndim == 1:
        a = _array("alpha", a, 1)
        _expect_shape("alpha", a, (steps,), "one bound per step, or (T, N) per taxi")
        a = np.repeat(a[:, None], big_n, axis=1)
    else:
        if a.ndim != 2:
            raise InstanceError(f"alpha must have shape (T,) or (T, N) (got shape {a.shape})")
        a = _array("alpha", a, 2)
        _expect_shape("alpha", a, (steps, big_n), "per taxi, or (T,) one bound per step")
    if np.any(a < 0):
        raise InstanceError("alpha must be >= 0 (it bounds a distance)")
    b = _array("beta", beta, 1)
    _expect_shape("beta", b, (steps,), "one weight per step")
    if np.any(b < 0):
        raise InstanceError("beta must be >= 0")

    given = [x is not None for x in (R1, R2, Rtilde)]
    if any(given) and not all(given):
        missing = [nm for nm, g in zip(ROBUST_ARRAYS, given, strict=True) if not g]
        raise InstanceError(f"the robust form needs R1, R2 and Rtilde; missing {missing}")
    if all(given):
        r1, r2 = _array("R1", R1, 2), _array("R2", R2, 2)
        rt = _array("Rtilde", Rtilde, 1)
        _expect_shape("R1", r1, (steps, n), "T steps x n regions")
        _expect_shape("R2", r2, (steps, n), "T steps x n regions")
        _expect_shape("Rtilde", rt, (steps,), "one total per step")
        if np.any(r1 < 0):
            raise InstanceError("R1 has negative demand")
        if np.any(r1 > r2):
            k, j = np.argwhere(r1 > r2)[0]
            raise InstanceError(
                f"R1 must be <= R2; at step {k + 1}, region {j}: {r1[k, j]} > {r2[k, j]}"
            )
        if np.any(rt <= 0):
            raise InstanceError(f"Rtilde must be > 0 (step {int(np.argmax(rt <= 0)) + 1} is not)")
        low, high = r1.sum(axis=1), r2.sum(axis=1)
        outside = (rt < low * (1 - 1e-9)) | (rt > high * (1 + 1e-9))
        if outside.any():
            k = int(np.argmax(outside))
            raise InstanceError(
                f"Rtilde must lie between the totals of R1 and R2 (it approximates the total "
                f"demand); at step {k + 1}: {rt[k]:g} is outside [{low[k]:g}, {high[k]:g}]"
            )
        robust = (r1, r2, rt)
    else:
        robust = (None, None, None)
    if np.any(rr < 0):
        raise InstanceError("r has negative demand")
    if not all(given) and np.any(rr.sum(axis=1) <= 0):
        k = int(np.argmax(rr.sum(axis=1) <= 0))
        raise InstanceError(
            f"r sums to 0 at step {k + 1}: the supply-demand ratio r/R is undefined without demand"
        )
    return Instance(p0, w, rr, c, a, b, *robust)


def load_instance(path: str | Path) -> Instance:
    """Read an instance from a ``.npz`` file with the arrays named as in :func:`make_instance`."""
    path = Path(path)
    if path.is_file():
        try:
            shapes = npz_shapes(path)
        except ValueError as exc:
            raise InstanceError(f"{path}: {exc}") from None
        sizes = {name: shape for name, (shape, _) in shapes.items()}
        W = sizes.get("W", ())
        if len(W) == 3 and math.prod(W[:2]) > MAX_FLOW_ARCS:
            raise InstanceError(
                f"{path}: N x n = {W[0]:,} x {W[1]:,} taxi-region pairs, more than the limit "
                f"of {MAX_FLOW_ARCS:,}"
            )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise InstanceError(f"{path}: no such instance file") from None
    except (OSError, ValueError, EOFError, TypeError, zipfile.BadZipFile, zlib.error) as exc:
        raise InstanceError(f"{path}: not a readable .npz instance ({exc})") from None
    required = list(INSTANCE_ARRAYS)
    if "r" in arrays and (np.ndim(arrays["r"]) != 2 or len(arrays["r"]) == 1):
        # T = 1 needs no C (and an r of another shape is named by its own check)
        required.remove("C")
    missing = [name for name in required if name not in arrays]
    if missing:
        raise InstanceError(f"{path}: missing array(s) {', '.join(missing)}")
    unknown = sorted(set(arrays) - set(INSTANCE_ARRAYS) - set(ROBUST_ARRAYS))
    if unknown:
        expected = ", ".join(INSTANCE_ARRAYS + ROBUST_ARRAYS)
        raise InstanceError(f"{path}: unknown array(s) {', '.join(unknown)}; expected {expected}")
    try:
        return make_instance(**{"C": None, **arrays})
    except InstanceError as exc:
        raise InstanceError(f"{path}: {exc}") from None


def save_instance(path: str | Path, instance: Instance) -> None:
    arrays = {name: getattr(instance, name) for name in INSTANCE_ARRAYS}
    if instance.robust:
        arrays |= {name: getattr(instance, name) for name in ROBUST_ARRAYS}
    np.savez(path, **arrays)


# --------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class Evaluation:
    """The objective of a given (possibly binary) plan X, with the smallest feasible d."""

    J_E: float
    J_D: float
    objective: float  # J_E + sum_k beta^k sum_i d^k_i
    d: np.ndarray  # (T, N)
    alpha_violation: float  # max(0, max_{k,i} d^k_i - alpha^k_i): the paper's epsilon


def plan_distances(instance: Instance, X: np.ndarray) -> np.ndarray:
    """The distances (T, N) plan X implies: d^1_i = ||P0_i - X^1_i W_i||_1 and, for k >= 2,
    d^k_i = ||X^{k-1}_i C^{k-1} W_i - X^k_i W_i||_1."""
    target = np.einsum("tij,ijc->tic", X, instance.W)  # X^k_i W_i, (T, N, 2)
    d = np.empty(X.shape[:2])
    d[0] = np.abs(instance.P0 - target[0]).sum(axis=1)
    for k in range(1, instance.T):
        # X^{k-1}_i C^{k-1} first: the three-operand einsum is O(N n^2) per coordinate
        expected = np.einsum("il,ilc->ic", X[k - 1] @ instance.C[k - 1], instance.W)
        d[k] = np.abs(expected - target[k]).sum(axis=1)
    return d


def mismatch(instance: Instance, X: np.ndarray) -> np.ndarray:
    """Per-step mismatch (T,): sum_j |x_j - r_j/R| nominal; sum_j max(|x_j - lo_j|, |x_j - hi_j|)
    robust, with x = 1'X^k / N (the worst case over the demand interval, Theorem 1)."""
    share = X.sum(axis=1) / instance.N
    lo, hi = instance.targets()
    return np.maximum(np.abs(share - lo), np.abs(share - hi)).sum(axis=1)


def evaluate(instance: Instance, X: np.ndarray) -> Evaluation:
    """Objective terms of plan X (T, N, n) with d set to the distances the plan implies."""
    X = np.asarray(X, dtype=float)
    if X.shape != (instance.T, instance.N, instance.n):
        raise InstanceError(
            f"X must have shape {(instance.T, instance.N, instance.n)}; got {X.shape}"
        )
    d = plan_distances(instance, X)
    j_e = float(mismatch(instance, X).sum())
    weighted = float((instance.beta * d.sum(axis=1)).sum())
    violation = float(max(0.0, np.max(d - instance.alpha)))
    return Evaluation(j_e, float(d.sum()), j_e + weighted, d, violation)


def round_rows(X1: np.ndarray) -> np.ndarray:
    """The paper's rounding: the largest entry of each row becomes 1, the others 0 (ties: the
    lowest region index)."""
    out = np.zeros_like(X1, dtype=float)
    out[np.arange(X1.shape[0]), np.argmax(X1, axis=1)] = 1.0
    return out


def random_instance(
    rng: np.random.Generator,
    N: int,
    n: int,
    T: int,
    *,
    side_m: float = 8000.0,
    alpha_m: float | None = None,
    beta: float = 1e-4,
    robust: bool = False,
) -> Instance:
    """A synthetic instance on a square city of ``side_m`` metres cut into a grid of about n
    equal regions: each taxi's station in a region is a uniform point of that region, taxis
    start anywhere, demand is uneven across regions, and C keeps about half of the taxis in
    their region. ``alpha_m`` defaults to ``side_m``, which every taxi can meet in its own region
    when there are at least 2 x 2 regions. For tests, benchmarks and examples."""
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    cell = np.array([side_m / cols, side_m / rows])
    corner = np.array([[j % cols, j // cols] for j in range(n)]) * cell
    W = corner[None] + rng.uniform(0, 1, (N, n, 2)) * cell
    P0 = rng.uniform(0, side_m, (N, 2))
    base = rng.gamma(2.0, 10.0, n)
    r = rng.poisson(base, (T, n)).astype(float) + 1.0
    stay = 0.5 * np.eye(n)
    C = 0.5 * rng.dirichlet(np.ones(n), (max(T - 1, 0), n)) + stay
    extra: dict[str, np.ndarray] = {}
    if robust:
        spread = np.sqrt(r)
        extra = {"R1": np.maximum(r - spread, 0.0), "R2": r + spread, "Rtilde": r.sum(axis=1)}
    return make_instance(
        P0, W, r, C, np.full(T, side_m if alpha_m is None else alpha_m), np.full(T, beta), **extra
    )
