"""The offset learner: online kernel least squares (NORMA) with fixed or curvature-bounded widths.

``o(x) = sum_i a_i * k_i(x)`` with Gaussian terms ``k_i(x) = exp(-0.5 * w_i * ||x - x_i||^2)``
(CONVENTIONS section 1). Pure numpy, no I/O: it can be lifted into a control loop as it is.

Invariants and conventions
- Inputs ``x``: shape ``(d_in,)``; batches ``X``: ``(n, d_in)``. Outputs / targets: ``(d_out,)`` and
  ``(n, d_out)``. For retargetting, ``x`` is the operator's 4 arm angles (rad) and the output the 7
  robot joints (rad), but nothing here depends on that.
- The target passed to ``update(x, y)`` is the target of the OFFSET: ``y = q - f_prior(x)``.
- A width ``w`` is an inverse squared length (``w = 1/sigma^2``, units 1/input^2). scikit-learn's
  ``gamma`` is ``w/2``.
- Terms are stored oldest first: ``centres (m, d_in)``, ``coefficients (m, d_out)`` and ``widths``
  ``(m,)`` (one width per term: ``FixedWidth`` and ``FixedCurvature(per_joint=False)``) or
  ``(m, d_out)`` (one width per term and output joint: ``FixedCurvature(per_joint=True)``).
- One update = (1) residual ``r = y - o(x)``, (2) decay every stored coefficient by
  ``(1 - eta*lambda)``, (3) append ``a = eta * r`` at ``x`` with the policy's width(s); then, with a
  budget ``B``, the oldest terms beyond ``B`` are dropped. ``eta = 1, lambda = 0`` reproduces the
  newest example exactly.
- ``FixedCurvature``: ``w = c / ||a||_2`` (vector mode) or ``w_d = c / |a_d|`` (per joint), so the
  second derivative of a lone term at its centre is ``-a*w``, of magnitude ``c`` (every joint is at
  most ``c`` in vector mode). Tiny corrections: ``w`` is capped at ``max_width`` when
  ``|a| <= c/max_width`` (the term's curvature is then ``|a|*max_width <= c``, reported as ``capped``;
  at equality the two widths agree and the report still says ``capped``). A ZERO residual still appends a
  term, with zero coefficient and the capped width: one term per example keeps examples and terms
  aligned (the model file and ``--drop`` rely on it) and it contributes exactly nothing. Huge
  corrections get tiny widths, floored at the smallest normal float so ``sigma`` stays finite; an
  optional ``min_width`` floor breaks the bound (``|a|*min_width > c``) and is reported as
  ``floored``. No residual gives NaN or inf; non-finite inputs and targets are refused.
- ``predict`` propagates NaN rows of ``X`` (undefined arm angles) to NaN rows of the output.
- Batch (``fit_batch``) with fixed widths is kernel ridge regression with the SUMMED loss
  ``sum_i 0.5*(y_i - o(x_i))^2 + 0.5*lambda*||o||^2``, i.e. ``(K + lambda*I) a = Y``, equal to
  scikit-learn ``KernelRidge(kernel="rbf", gamma=w/2, alpha=lambda)`` (the averaged loss would be
  ``alpha = m*lambda``). ``lambda = 0`` uses ``lstsq`` (minimum-norm interpolant, singular
  directions from duplicate examples dropped at ``rcond=1e-12``) instead of a solve.
- Curvature of sums (``curvature_report``, measured, never assumed): close terms exceed ``c``. Two
  equal same-sign terms at distance ``d``: along the line joining them 2c (d=0), 1.32c (d=sigma),
  as CONVENTIONS tabulates; but with 2+ input dimensions the peak is ACROSS that line: at the
  midpoint ``2 exp(-d^2 / (8 sigma^2)) c`` (1.77c at d=sigma, 1.21c at 2 sigma), near each centre
  about ``(1 + exp(-d^2 / (2 sigma^2))) c`` (1.01c at 3 sigma).
  Opposite signs: 1.45c at d=sqrt(3) sigma in any dimension. Hence the default: all directions.
  ``local_curvature`` measures near one term in O(m) (training's per-example rows);
  ``curvature_report`` is global and blocked: memory O(m) per block of start points, time O(m^2),
  terms beyond ``exp(-40)`` of a block left out (their share is below 3e-16 of their own curvature).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from .errors import RetargetError

__all__ = [
    "BatchInfo",
    "CurvatureReport",
    "FixedCurvature",
    "FixedWidth",
    "LearnerParameterError",
    "OffsetLearner",
    "Policy",
    "UpdateReport",
    "curvature_report",
    "hessians",
    "local_curvature",
    "make_policy",
    "max_curvature",
    "second_derivatives",
]

POLICY_NAMES = ("fixed-width", "fixed-curvature")
_TINY = float(np.finfo(float).tiny)  # smallest normal float: floor for widths (sigma stays finite)
_INITIAL_CAPACITY = 16
_DIRECT_PREDICT_MAX = 64  # batches up to this many rows use exact differences, larger ones GEMM
_CHUNK_ELEMENTS = 1 << 20  # (rows x terms) per predict chunk: ~8 MB of float64
#: (points x terms x outputs) per block of shared-width Hessians. OpenBLAS runs a GEMM above 2^18
#: multiply-adds (M*N*K) on several threads, and on a busy machine those threads wait for each other:
#: a 5,000-term curvature report took 20 s instead of 3.3 s. Below it, one thread and cache-sized
#: temporaries (2 MB).
_SHARED_BLOCK = 1 << 18


class LearnerParameterError(RetargetError, ValueError):
    """An invalid learner parameter or input; a RetargetError (CLI: exit 2) and a ValueError."""


def _positive(owner: str, name: str, value: object, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise LearnerParameterError(f"{owner}: {name} must be a number > 0 (got {value!r})") from None
    if not math.isfinite(v) or v <= 0.0:
        raise LearnerParameterError(f"{owner}: {name} must be a finite number > 0 (got {value!r})")
    return v


# ----------------------------------------------------------------------------------------- policies


@dataclass(frozen=True)
class FixedWidth:
    """The paper's baseline: every term has the same width ``w`` (1/input^2); widths shape ``(m,)``."""

    width: float

    name = "fixed-width"
    per_joint = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", _positive("FixedWidth", "width", self.width))

    def widths_for(self, coefficient: np.ndarray) -> tuple[float, bool, bool]:
        """Width of a new term with ``coefficient (d_out,)``: ``(w, capped, floored)``."""
        return self.width, False, False

    def to_dict(self) -> dict[str, object]:
        return {"policy": self.name, "width": self.width}


@dataclass(frozen=True)
class FixedCurvature:
    """Fixed maximum curvature ``c`` (the paper's contribution): ``|a_i| * w_i = c``.

    ``per_joint=False`` (default): one width per term from the coefficient vector,
    ``w_i = c / ||a_i||_2``; widths shape ``(m,)``. ``per_joint=True``: ``w_id = c / |a_id|``, widths
    shape ``(m, d_out)``; each output then behaves as an independent scalar learner.
    ``max_width`` caps widths of negligible corrections (reported as ``capped``); ``min_width``
    (optional) floors widths of huge corrections and so BREAKS the bound (reported as ``floored``).
    """

    curvature: float
    max_width: float = 1e4
    min_width: float | None = None
    per_joint: bool = False

    name = "fixed-curvature"

    def __post_init__(self) -> None:
        c = _positive("FixedCurvature", "curvature", self.curvature)
        wmax = _positive("FixedCurvature", "max_width", self.max_width)
        wmin = _positive("FixedCurvature", "min_width", self.min_width, allow_none=True)
        if wmin is not None and wmin > wmax:  # type: ignore[operator]
            raise LearnerParameterError(
                f"FixedCurvature: min_width ({wmin}) must not exceed max_width ({wmax})"
            )
        if not isinstance(self.per_joint, (bool, np.bool_)):
            raise LearnerParameterError(
                f"FixedCurvature: per_joint must be True or False (got {self.per_joint!r})"
            )
        object.__setattr__(self, "curvature", c)
        object.__setattr__(self, "max_width", wmax)
        object.__setattr__(self, "min_width", wmin)
        object.__setattr__(self, "per_joint", bool(self.per_joint))

    def widths_for(self, coefficient: np.ndarray) -> tuple[float | np.ndarray, bool, bool]:
        """Width(s) of a new term: ``(w, capped, floored)``; ``w`` float, or ``(d_out,)`` per joint."""
        if self.per_joint:
            mag = np.abs(coefficient)
            # c/|a| without dividing by zero: |a| <= c/max_width means the cap applies anyway.
            capped_mask = mag * self.max_width <= self.curvature
            w = np.full(mag.shape, self.max_width)
            np.divide(self.curvature, mag, out=w, where=~capped_mask)
            w = np.maximum(w, _TINY)
            floored = False
            if self.min_width is not None:
                low = w < self.min_width
                floored = bool(low.any())
                w[low] = self.min_width
            return w, bool(capped_mask.any()), floored
        amax = float(np.max(np.abs(coefficient)))
        if amax > 1e150:  # the squares would overflow: scale first
            unit = coefficient / amax
            norm = amax * math.sqrt(float(np.dot(unit, unit)))
        else:
            norm = math.sqrt(float(np.dot(coefficient, coefficient)))
        if norm * self.max_width <= self.curvature:
            return self.max_width, True, False
        w = max(self.curvature / norm, _TINY)
        if self.min_width is not None and w < self.min_width:
            return self.min_width, False, True
        return w, False, False

    def to_dict(self) -> dict[str, object]:
        return {
            "policy": self.name,
            "curvature": self.curvature,
            "max_width": self.max_width,
            "min_width": self.min_width,
            "per_joint": self.per_joint,
        }


Policy = Union[FixedWidth, FixedCurvature]


def make_policy(
    policy: str,
    *,
    width: float = 4.0,
    curvature: float = 2.0,
    max_width: float = 1e4,
    min_width: float | None = None,
    per_joint: bool | str = False,
) -> Policy:
    """A policy from its config name (``fixed-width`` | ``fixed-curvature``) and named parameters.

    ``per_joint`` accepts a bool or the config spellings ``"vector"`` / ``"per-joint"``.
    """
    if isinstance(per_joint, str):
        if per_joint not in ("vector", "per-joint"):
            raise LearnerParameterError(
                f"kernel.per_joint must be one of vector, per-joint (got {per_joint!r})"
            )
        per_joint = per_joint == "per-joint"
    if policy == "fixed-width":
        return FixedWidth(width=width)
    if policy == "fixed-curvature":
        return FixedCurvature(curvature, max_width=max_width, min_width=min_width, per_joint=per_joint)
    raise LearnerParameterError(
        f"kernel.policy must be one of {', '.join(POLICY_NAMES)} (got {policy!r})"
    )


# -------------------------------------------------------------------------------------- reports


@dataclass(frozen=True)
class UpdateReport:
    """What one ``update`` did. Arrays are ``(d_out,)``; ``width``/``sigma`` float or ``(d_out,)``.

    ``curvature`` is the new term's own largest ``|a_d| * w_d`` at its centre (neighbours ignored):
    ``c`` when the bound rule applied, less when ``capped``, more when ``floored``.
    """

    index: int  # 0-based count of updates before this one
    residual: np.ndarray  # r = y - o(x) before the update
    coefficient: np.ndarray  # a = eta * r, stored
    width: float | np.ndarray
    sigma: float | np.ndarray  # 1/sqrt(width): the reach of the correction
    curvature: float
    capped: bool  # max_width applied (negligible correction)
    floored: bool  # min_width applied (the curvature bound is broken)
    evicted: int  # oldest terms dropped by the budget

    @property
    def residual_norm(self) -> float:
        return float(np.linalg.norm(self.residual))


@dataclass(frozen=True)
class BatchInfo:
    """How a batch fit went. ``rounds`` of the width/coefficient fixed point (1 for fixed widths).

    ``width_change``: largest ``|log(w_policy / w)|`` at the end (~relative; 0 for fixed widths).
    ``bound_error``: largest relative violation of ``|a_i| w_i = c`` among terms neither capped nor
    floored at the end (0 for fixed widths). ``converged``: ``width_change <= tol``.
    """

    rounds: int
    converged: bool
    width_change: float
    bound_error: float
    solver: str  # "solve" (lambda > 0) or "lstsq" (lambda = 0)
    loss: str = "summed"  # sum_i 0.5 r_i^2 + 0.5 lambda ||o||^2  (sklearn alpha = lambda)
    n_capped: int = 0
    n_floored: int = 0
    max_residual: float = 0.0  # largest |y_i - o(x_i)| over the examples after the fit


@dataclass(frozen=True)
class CurvatureReport:
    """Largest ``|second derivative|`` of ``o`` found (rad per input^2 for retargetting).

    ``value`` = ``per_joint.max()``; ``point (d_in,)``, ``direction (d_in,)`` (unit) and ``joint``
    (output index) locate it. ``bound`` is ``c`` for ``FixedCurvature`` (else None) and
    ``ratio = value / bound``.
    """

    value: float
    per_joint: np.ndarray  # (d_out,)
    joint: int
    point: np.ndarray
    direction: np.ndarray
    bound: float | None
    n_starts: int

    @property
    def ratio(self) -> float | None:
        return None if self.bound is None else self.value / self.bound

    @property
    def exceeds(self) -> bool:
        """True when the bound is exceeded by more than 1e-6 relative (close or repeated examples)."""
        return self.bound is not None and self.value > self.bound * (1.0 + 1e-6)


# -------------------------------------------------------------------------------------- learner


def _as_vector(name: str, value: object, expected: int | None) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        v = v.reshape(1)
    if v.ndim != 1:
        raise LearnerParameterError(f"{name} must be a 1-D array (got shape {v.shape})")
    if expected is not None and v.shape[0] != expected:
        raise LearnerParameterError(f"{name} must have {expected} entries (got {v.shape[0]})")
    if not np.isfinite(v).all():
        raise LearnerParameterError(f"{name} must be finite (got {v.tolist()})")
    return v


class OffsetLearner:
    """Online kernel least squares for the offset ``o``; see the module docstring for conventions.

    ``learning_rate`` eta in (0, 1]; ``regularization`` lambda >= 0 with ``eta*lambda <= 1``;
    ``budget`` None or the number of newest terms kept. ``n_inputs``/``n_outputs`` (optional) fix the
    dimensions before the first update; otherwise the first update sets them. Before any update
    with ``n_outputs`` unknown, ``predict`` returns a zero column ``(n, 1)`` that broadcasts against
    any prior.
    """

    def __init__(
        self,
        policy: Policy,
        learning_rate: float = 1.0,
        regularization: float = 0.0,
        budget: int | None = None,
        *,
        n_inputs: int | None = None,
        n_outputs: int | None = None,
    ) -> None:
        if not isinstance(policy, (FixedWidth, FixedCurvature)):
            raise LearnerParameterError(
                f"policy must be FixedWidth(...) or FixedCurvature(...) (got {policy!r})"
            )
        eta = _positive("OffsetLearner", "learning_rate", learning_rate)
        if eta > 1.0:  # type: ignore[operator]
            raise LearnerParameterError(f"OffsetLearner: learning_rate must be in (0, 1] (got {eta})")
        try:
            lam = float(regularization)
        except (TypeError, ValueError):
            lam = float("nan")
        if not math.isfinite(lam) or lam < 0.0 or eta * lam > 1.0:  # type: ignore[operator]
            raise LearnerParameterError(
                "OffsetLearner: regularization must be >= 0 with learning_rate*regularization <= 1 "
                f"(got {regularization!r})"
            )
        if budget is not None and (
            isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1
        ):
            raise LearnerParameterError(
                f"OffsetLearner: budget must be None or an integer >= 1 (got {budget!r})"
            )
        for name, dim in (("n_inputs", n_inputs), ("n_outputs", n_outputs)):
            if dim is not None and (not isinstance(dim, (int, np.integer)) or dim < 1):
                raise LearnerParameterError(f"OffsetLearner: {name} must be an integer >= 1 (got {dim!r})")
        self.policy: Policy = policy
        self.learning_rate: float = float(eta)  # type: ignore[arg-type]
        self.regularization: float = lam
        self.budget: int | None = None if budget is None else int(budget)
        self.n_updates = 0  # examples seen (including evicted ones)
        self.fit_info: BatchInfo | None = None  # set by fit_batch
        self._m = 0
        self._d_in = None if n_inputs is None else int(n_inputs)
        self._d_out = None if n_outputs is None else int(n_outputs)
        self._c = np.empty((0, 0))  # centres (cap, d_in)
        self._a = np.empty((0, 0))  # coefficients (cap, d_out)
        self._w = np.empty((0,))  # widths (cap,) or (cap, d_out)
        self._nhw = np.empty((0,))  # -0.5 * widths, same shape: saves a multiply per predict
        if self._d_in is not None and self._d_out is not None:
            self._allocate(_INITIAL_CAPACITY)

    # ---------------------------------------------------------------- storage
    def _allocate(self, capacity: int) -> None:
        """(Re)allocate the growing arrays with room for ``capacity`` terms, keeping the first m."""
        m, d_in, d_out = self._m, self._d_in, self._d_out
        assert d_in is not None and d_out is not None
        wshape = (capacity, d_out) if self.policy.per_joint else (capacity,)
        c, a, w = np.empty((capacity, d_in)), np.empty((capacity, d_out)), np.empty(wshape)
        if m:
            c[:m], a[:m], w[:m] = self._c[:m], self._a[:m], self._w[:m]
        self._c, self._a, self._w = c, a, w
        self._nhw = -0.5 * w
        self._buf = np.empty((capacity, d_in))  # scratch for single-point evaluation
        self._sq = np.empty(capacity)
        self._ones = np.ones(d_in)

    @property
    def n_terms(self) -> int:
        return self._m

    @property
    def n_inputs(self) -> int | None:
        return self._d_in

    @property
    def n_outputs(self) -> int | None:
        return self._d_out

    @property
    def centres(self) -> np.ndarray:
        """``(m, d_in)`` copy, oldest first."""
        return self._c[: self._m].copy() if self._m else np.zeros((0, self._d_in or 0))

    @property
    def coefficients(self) -> np.ndarray:
        """``(m, d_out)`` copy (after decay), oldest first."""
        return self._a[: self._m].copy() if self._m else np.zeros((0, self._d_out or 0))

    @property
    def widths(self) -> np.ndarray:
        """``(m,)`` (one width per term) or ``(m, d_out)`` (``FixedCurvature(per_joint=True)``)."""
        if self._m:
            return self._w[: self._m].copy()
        return np.zeros((0, self._d_out or 0)) if self.policy.per_joint else np.zeros(0)

    @property
    def sigmas(self) -> np.ndarray:
        """``1/sqrt(widths)``, same shape as ``widths``: each term's reach in input units."""
        return 1.0 / np.sqrt(self.widths)

    def copy(self) -> "OffsetLearner":
        """An independent snapshot (arrays trimmed to ``n_terms``): the function after an example."""
        new = OffsetLearner.__new__(OffsetLearner)
        new.__dict__.update(self.__dict__)
        if self._d_in is not None and self._d_out is not None:
            m = self._m
            new._c, new._a, new._w = self._c[:m].copy(), self._a[:m].copy(), self._w[:m].copy()
            new._nhw = -0.5 * new._w
            new._buf, new._sq = np.empty((m, self._d_in)), np.empty(m)
            new._ones = np.ones(self._d_in)
        return new

    @classmethod
    def from_terms(
        cls,
        centres: np.ndarray,
        coefficients: np.ndarray,
        widths: np.ndarray,
        policy: Policy,
        learning_rate: float = 1.0,
        regularization: float = 0.0,
        budget: int | None = None,
        n_updates: int | None = None,
    ) -> "OffsetLearner":
        """Rebuild a learner from stored terms (e.g. a model file); shapes as the properties'."""
        c = np.asarray(centres, dtype=float)
        a = np.asarray(coefficients, dtype=float)
        w = np.asarray(widths, dtype=float)
        if c.ndim != 2 or c.shape[1] < 1:
            raise LearnerParameterError(f"centres must have shape (m, d_in) (got {c.shape})")
        m = c.shape[0]
        if a.ndim != 2 or a.shape[0] != m or a.shape[1] < 1:
            raise LearnerParameterError(f"coefficients must have shape ({m}, d_out) (got {a.shape})")
        wshape = (m, a.shape[1]) if policy.per_joint else (m,)
        if w.shape != wshape:
            raise LearnerParameterError(
                f"widths must have shape {wshape} for policy {policy.name}"
                f"{' per_joint' if policy.per_joint else ''} (got {w.shape})"
            )
        for name, arr in (("centres", c), ("coefficients", a), ("widths", w)):
            if not np.isfinite(arr).all():
                raise LearnerParameterError(f"{name} must be finite")
        if (w <= 0).any():
            raise LearnerParameterError("widths must be > 0")
        new = cls(policy, learning_rate, regularization, budget, n_inputs=c.shape[1], n_outputs=a.shape[1])
        if budget is not None and m > budget:  # keep the newest, as updates would have
            c, a, w, m = c[-budget:], a[-budget:], w[-budget:], budget
        new._allocate(max(m, _INITIAL_CAPACITY))
        new._c[:m], new._a[:m], new._w[:m] = c, a, w
        new._nhw[:m] = -0.5 * w
        new._m = m
        new.n_updates = m if n_updates is None else int(n_updates)
        return new

    # ---------------------------------------------------------------- evaluation
    def _eval_point(self, x: np.ndarray) -> np.ndarray:
        """``o(x)`` for one point with exact differences on preallocated buffers: ``(d_out,)``."""
        m = self._m
        if m == 0:
            return np.zeros(self._d_out or 1)
        d = np.subtract(self._c[:m], x, out=self._buf[:m])
        np.multiply(d, d, out=d)
        sq = np.matmul(d, self._ones, out=self._sq[:m])  # row sums; faster than sum(axis=1)
        if self.policy.per_joint:
            k = np.exp(self._nhw[:m] * sq[:, None])  # (m, d_out)
            return np.einsum("ij,ij->j", k, self._a[:m])
        np.multiply(sq, self._nhw[:m], out=sq)
        np.exp(sq, out=sq)
        return sq @ self._a[:m]

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """``o(x)`` for a single input ``x (d_in,)`` -> ``(d_out,)``: the control-loop path."""
        x = np.asarray(x, dtype=float)
        if self._d_in is None and x.ndim == 1:  # nothing learnt yet, dimensions unknown
            return np.zeros(self._d_out or 1)
        if x.shape != (self._d_in,):
            raise LearnerParameterError(f"x must have shape ({self._d_in},) (got {x.shape})")
        return self._eval_point(x)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``o(X)`` for ``X (n, d_in)`` -> ``(n, d_out)``; vectorised, chunked for large ``n``.

        Up to 64 rows use exact differences; larger batches use the GEMM expansion
        ``|x|^2 + |c|^2 - 2 x.c`` about the centres' mean (error ~ eps * w * spread^2, which for
        fixed curvature is bounded by ~ c * eps * spread^2 in the output).
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or (self._d_in is not None and X.shape[1] != self._d_in):
            raise LearnerParameterError(
                f"X must have shape (n, {self._d_in if self._d_in is not None else 'd_in'}) "
                f"(got {X.shape})"
            )
        n, m = X.shape[0], self._m
        if m == 0:
            return np.zeros((n, self._d_out or 1))
        if n <= _DIRECT_PREDICT_MAX:
            return self._predict_direct(X)
        return self._predict_gemm(X)

    def _predict_direct(self, X: np.ndarray) -> np.ndarray:
        m = self._m
        diff = X[:, None, :] - self._c[None, :m, :]
        sq = np.einsum("nmd,nmd->nm", diff, diff)
        if self.policy.per_joint:
            k = np.exp(sq[:, :, None] * self._nhw[None, :m, :])
            return np.einsum("nmj,mj->nj", k, self._a[:m])
        return np.exp(sq * self._nhw[:m]) @ self._a[:m]

    def _predict_gemm(self, X: np.ndarray) -> np.ndarray:
        m, d_out = self._m, self._a.shape[1]
        C, A, nhw = self._c[:m], self._a[:m], self._nhw[:m]
        mu = C.mean(axis=0)  # centring keeps the expansion's cancellation error small
        Cc = C - mu
        cn = np.einsum("md,md->m", Cc, Cc)
        out = np.empty((X.shape[0], d_out))
        rows = max(256, _CHUNK_ELEMENTS // m)
        for s in range(0, X.shape[0], rows):  # loop over chunks of frames, not frames
            Xc = X[s : s + rows] - mu
            sq = Xc @ Cc.T
            sq *= -2.0
            sq += np.einsum("nd,nd->n", Xc, Xc)[:, None]
            sq += cn
            np.maximum(sq, 0.0, out=sq)  # NaN rows stay NaN
            if self.policy.per_joint:  # d_out exponentials per term: ~d_out times the cost
                tmp = np.empty_like(sq)
                for j in range(d_out):  # loop over output joints
                    np.multiply(sq, nhw[:, j], out=tmp)
                    np.exp(tmp, out=tmp)
                    np.matmul(tmp, A[:, j], out=out[s : s + rows, j])
            else:
                sq *= nhw
                np.exp(sq, out=sq)
                np.matmul(sq, A, out=out[s : s + rows])
        return out

    # ---------------------------------------------------------------- learning
    def update(self, x: np.ndarray, y: np.ndarray) -> UpdateReport:
        """One NORMA step towards ``o(x) = y`` (``y`` is the OFFSET target ``q - f_prior(x)``).

        Order: residual, decay, append (CONVENTIONS 1); then the budget drops the oldest terms.
        Cost linear in the number of terms (amortised O(1) growth, in-place decay).
        """
        x = _as_vector("x", x, self._d_in)
        y = _as_vector("y", y, self._d_out)
        if self._d_in is None or self._d_out is None:
            self._d_in, self._d_out = x.shape[0], y.shape[0]
            self._allocate(_INITIAL_CAPACITY)
        residual = y - self._eval_point(x)
        factor = 1.0 - self.learning_rate * self.regularization
        m = self._m
        if factor != 1.0 and m:
            self._a[:m] *= factor
        a = self.learning_rate * residual
        w, capped, floored = self.policy.widths_for(a)
        evicted = 0
        if self.budget is not None and m >= self.budget:
            evicted = m - self.budget + 1
            keep = self.budget - 1
            for arr in (self._c, self._a, self._w, self._nhw):  # memmove, O(m)
                arr[:keep] = arr[m - keep : m]
            m = keep
        if m == self._c.shape[0]:
            self._allocate(max(_INITIAL_CAPACITY, 2 * m))
        self._c[m], self._a[m], self._w[m] = x, a, w
        self._nhw[m] = -0.5 * self._w[m]
        self._m = m + 1
        index = self.n_updates
        self.n_updates += 1
        if isinstance(w, np.ndarray):
            w_out: float | np.ndarray = w.copy()
            sigma: float | np.ndarray = 1.0 / np.sqrt(w)
            curv = float(np.max(np.abs(a) * w))
        else:
            w_out, sigma = float(w), 1.0 / math.sqrt(w)
            curv = float(np.max(np.abs(a))) * float(w)
        return UpdateReport(index, residual, a, w_out, sigma, curv, capped, floored, evicted)

    @classmethod
    def fit_batch(
        cls,
        X: np.ndarray,
        Y: np.ndarray,
        policy: Policy,
        regularization: float = 0.0,
        *,
        learning_rate: float = 1.0,
        budget: int | None = None,
        max_rounds: int = 100,
        tol: float = 1e-9,
    ) -> "OffsetLearner":
        """The batch solution for examples ``X (m, d_in)``, offset targets ``Y (m, d_out)``.

        Fixed width: ``(K + lambda I) A = Y`` (summed loss; sklearn ``KernelRidge(alpha=lambda,
        gamma=w/2)``). ``FixedCurvature``: widths and coefficients iterated to a fixed point
        (start ``w_i`` from ``a_i = y_i``; solve ``A`` for the widths, with ``K_ij`` using term j's
        width; ``w_i <- policy(a_i)``, geometric damping 1/2 after oscillation), at most
        ``max_rounds``; ``fit_info`` (BatchInfo) says how close it got. ``budget`` keeps the last
        examples only. ``learning_rate``/``budget`` also apply to later online updates.
        """
        X = np.asarray(X, dtype=float)
        Y = np.asarray(Y, dtype=float)
        if Y.ndim == 1:
            Y = Y[:, None]
        if X.ndim != 2 or Y.ndim != 2 or X.shape[0] != Y.shape[0] or X.shape[0] == 0:
            raise LearnerParameterError(
                f"fit_batch: X must be (m, d_in) and Y (m, d_out) with m >= 1 (got {X.shape}, {Y.shape})"
            )
        if not (np.isfinite(X).all() and np.isfinite(Y).all()):
            raise LearnerParameterError("fit_batch: X and Y must be finite")
        if not isinstance(max_rounds, (int, np.integer)) or max_rounds < 1:
            raise LearnerParameterError(f"fit_batch: max_rounds must be an integer >= 1 (got {max_rounds!r})")
        learner = cls(policy, learning_rate, regularization, budget)  # validates the parameters
        if budget is not None and X.shape[0] > budget:
            X, Y = X[-budget:], Y[-budget:]
        lam = learner.regularization
        sq = _sqdist(X, X)
        solver = "solve" if lam > 0 else "lstsq"
        if isinstance(policy, FixedWidth):
            widths = np.full(X.shape[0], policy.width)
            A = _solve(np.exp(-0.5 * policy.width * sq), Y, lam)
            info = BatchInfo(1, True, 0.0, 0.0, solver)
        else:
            A, widths, info = _fit_curvature(sq, Y, policy, lam, max_rounds, tol, solver)
        learner = cls.from_terms(X, A, widths, policy, learning_rate, regularization, budget)
        resid = float(np.max(np.abs(Y - learner.predict(X))))
        learner.fit_info = dataclasses.replace(info, max_residual=resid)
        return learner

    def __repr__(self) -> str:
        return (
            f"OffsetLearner({self.policy!r}, learning_rate={self.learning_rate}, "
            f"regularization={self.regularization}, budget={self.budget}; n_terms={self._m})"
        )


# ----------------------------------------------------------------------------------- batch helpers


def _sqdist(X: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Exact squared distances ``(n, m)`` by differences (batch sizes here are examples, small)."""
    d = X[:, None, :] - C[None, :, :]
    return np.einsum("nmd,nmd->nm", d, d)


def _solve(K: np.ndarray, Y: np.ndarray, lam: float) -> np.ndarray:
    """``(K + lam I)^-1 Y``; ``lam = 0`` -> minimum-norm least squares (rcond 1e-12)."""
    if lam > 0:
        return np.linalg.solve(K + lam * np.eye(K.shape[0]), Y)
    return np.linalg.lstsq(K, Y, rcond=1e-12)[0]


def _policy_widths(policy: FixedCurvature, A: np.ndarray) -> tuple[np.ndarray, int, int]:
    """``policy.widths_for`` of every row of ``A (m, d_out)``, vectorised; with the numbers of
    capped and floored terms."""
    if policy.per_joint:
        mag = np.abs(A)
    else:  # overflow-safe row norms
        amax = np.abs(A).max(axis=1)
        scale = np.where(amax > 0, amax, 1.0)
        mag = amax * np.linalg.norm(A / scale[:, None], axis=1)
    capped = mag * policy.max_width <= policy.curvature
    w = np.full(mag.shape, policy.max_width)
    np.divide(policy.curvature, mag, out=w, where=~capped)
    w = np.maximum(w, _TINY)
    floored = np.zeros(mag.shape, dtype=bool)
    if policy.min_width is not None:
        floored = w < policy.min_width
        w[floored] = policy.min_width
    if policy.per_joint:
        return w, int(capped.any(axis=1).sum()), int(floored.any(axis=1).sum())
    return w, int(capped.sum()), int(floored.sum())


def _fit_curvature(
    sq: np.ndarray, Y: np.ndarray, policy: FixedCurvature, lam: float, max_rounds: int, tol: float,
    solver: str,
) -> tuple[np.ndarray, np.ndarray, BatchInfo]:
    """Fixed point of ``A = solve(K(w), Y)``, ``w = policy(A)``; damped when the change grows."""
    widths, _, _ = _policy_widths(policy, Y)
    prev_change, damping, rounds = np.inf, 1.0, 0
    for rounds in range(1, max_rounds + 1):
        A = _solve_varying(sq, widths, Y, lam, policy.per_joint)
        target, _, _ = _policy_widths(policy, A)
        change = float(np.max(np.abs(np.log(target / widths))))
        if change <= tol:
            break
        if change >= prev_change:  # not contracting (oscillation): geometric damping
            damping = max(0.1, 0.5 * damping)
        prev_change = change
        widths = widths * (target / widths) ** damping
    else:  # rounds exhausted: coefficients for the last widths, and how far from the fixed point
        A = _solve_varying(sq, widths, Y, lam, policy.per_joint)
        target, _, _ = _policy_widths(policy, A)
        change = float(np.max(np.abs(np.log(target / widths))))
    _, n_cap, n_floor = _policy_widths(policy, A)
    mag = np.abs(A) if policy.per_joint else np.linalg.norm(A, axis=1)
    free = mag * policy.max_width > policy.curvature  # capped terms are below the bound by design
    if policy.min_width is not None:
        free &= widths > policy.min_width * (1 + 1e-12)  # floored terms break it by design
    err = np.abs(mag * widths / policy.curvature - 1.0)[free]
    bound_error = float(err.max()) if err.size else 0.0
    info = BatchInfo(rounds, change <= tol, change, bound_error, solver, n_capped=n_cap, n_floored=n_floor)
    return A, widths, info


def _solve_varying(sq: np.ndarray, widths: np.ndarray, Y: np.ndarray, lam: float, per_joint: bool) -> np.ndarray:
    """Coefficients for fixed per-term widths: ``K_ij = exp(-0.5 w_j |x_i - x_j|^2)``."""
    if not per_joint:
        return _solve(np.exp(-0.5 * sq * widths[None, :]), Y, lam)
    A = np.empty_like(Y)
    for j in range(Y.shape[1]):  # loop over output joints: each is its own scalar problem
        A[:, j] = _solve(np.exp(-0.5 * sq * widths[None, :, j]), Y[:, j : j + 1], lam)[:, 0]
    return A


# -------------------------------------------------------------------------------------- curvature


def _terms(learner: OffsetLearner) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres, coefficients and widths as ``(m, d_out)`` (per-term widths broadcast)."""
    w = learner.widths
    a = learner.coefficients
    if w.ndim == 1:
        w = np.broadcast_to(w[:, None], a.shape)
    return learner.centres, a, w


def _as_points(learner: OffsetLearner, points: np.ndarray) -> np.ndarray:
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != learner.n_inputs:
        raise LearnerParameterError(f"points must have shape (p, {learner.n_inputs}) (got {P.shape})")
    return P


def _as_directions(learner: OffsetLearner, directions: np.ndarray) -> np.ndarray:
    U = np.asarray(directions, dtype=float)
    if U.ndim == 1:
        U = U[None, :]
    if U.ndim != 2 or U.shape[1] != learner.n_inputs:
        raise LearnerParameterError(f"directions must have shape (k, {learner.n_inputs}) (got {U.shape})")
    norms = np.linalg.norm(U, axis=1)
    if not (np.isfinite(norms).all() and (norms > 0).all()):
        raise LearnerParameterError("directions must be finite and non-zero")
    return U / norms[:, None]


def second_derivatives(learner: OffsetLearner, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Signed ``d^2 o_j / dt^2`` along unit ``directions (k, d_in)`` at ``points (p, d_in)``.

    Returns ``(p, k, d_out)``. Per term: ``a k(x) (w^2 (u.(x - x_i))^2 - w)``.
    """
    P, U = _as_points(learner, points), _as_directions(learner, directions)
    C, A, W = _terms(learner)
    if C.shape[0] == 0:
        return np.zeros((P.shape[0], U.shape[0], A.shape[1]))
    delta = P[:, None, :] - C[None, :, :]  # (p, m, d_in)
    sq = np.einsum("pmd,pmd->pm", delta, delta)
    akw = A[None] * W[None] * np.exp(-0.5 * W[None] * sq[:, :, None])  # (p, m, d_out)
    proj = np.einsum("pmd,kd->pmk", delta, U)  # (p, m, k)
    # w^2 (u.d)^2 as (a w k) * (w (u.d)^2): w^2 alone overflows for w > 1e154 (inf * 0 = NaN at a centre).
    wproj2 = W[None, :, None, :] * (proj**2)[:, :, :, None]  # (p, m, k, d_out)
    return np.einsum("pmj,pmkj->pkj", akw, wproj2) - akw.sum(axis=1)[:, None, :]


def hessians(learner: OffsetLearner, points: np.ndarray) -> np.ndarray:
    """Hessians of every output at ``points (p, d_in)``: ``(p, d_out, d_in, d_in)``.

    Per term: ``a k(x) (w^2 dd^T - w I)`` with ``d = x - x_i``.
    """
    P = _as_points(learner, points)
    C, A, W = _terms(learner)
    d_in, d_out = P.shape[1], A.shape[1]
    if C.shape[0] == 0:
        return np.zeros((P.shape[0], d_out, d_in, d_in))
    delta = P[:, None, :] - C[None, :, :]
    sq = np.einsum("pmd,pmd->pm", delta, delta)
    akw = A[None] * W[None] * np.exp(-0.5 * W[None] * sq[:, :, None])  # (p, m, d_out)
    outer = (delta[:, :, :, None] * delta[:, :, None, :]).reshape(P.shape[0], C.shape[0], -1)
    # w^2 dd^T as (a w k) * (w dd^T), never forming w^2 (it overflows for w > 1e154: inf * 0 = NaN).
    w_outer = W[None, :, :, None] * outer[:, :, None, :]  # (p, m, d_out, d_in^2)
    H = np.einsum("pmj,pmje->pje", akw, w_outer).reshape(-1, d_out, d_in, d_in)
    H -= akw.sum(axis=1)[:, :, None, None] * np.eye(d_in)
    return H


def _hessian_stack(C: np.ndarray, a: np.ndarray, w: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Hessians ``(..., d_in, d_in)`` at points ``P (..., d_in)`` of the single outputs whose terms have
    coefficients ``a (..., m)`` and widths ``w (..., m)`` (broadcast against ``P``'s leading shape).

    Per term ``a k (w^2 dd^T - w I)``, summed as ``(a w k sqrt(w) d)^T (sqrt(w) d)`` by one batched
    matmul: w^2 alone overflows for w > 1e154, and inf * 0 at a centre made NaN (eigh then raised).
    """
    delta = P[..., None, :] - C  # (..., m, d_in)
    sq = np.einsum("...md,...md->...m", delta, delta)
    akw = a * w * _kernel(w * sq)
    delta = delta * np.sqrt(w)[..., None]
    H = np.matmul(np.swapaxes(delta * akw[..., None], -1, -2), delta)
    H -= akw.sum(axis=-1)[..., None, None] * np.eye(C.shape[1])
    return H


def _kernel(wsq: np.ndarray) -> np.ndarray:
    """``exp(-0.5 w |d|^2)`` from ``w |d|^2``, exactly 0 where the exponent is below
    ``-_NEGLIGIBLE_EXPONENT`` (the term's Hessian there is below ~3e-16 of its own curvature):
    the underflowing values would otherwise be subnormal floats, on which every later multiply and
    sum runs ~100x slower (a 5,000-example curvature report took 20 s instead of 1)."""
    out = np.exp(-0.5 * wsq)
    out[wsq > 2.0 * _NEGLIGIBLE_EXPONENT] = 0.0
    return out


def _hessians_shared_width(C: np.ndarray, A: np.ndarray, w: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Hessians ``(p, J, d_in, d_in)`` at ``P (p, d_in)`` of the outputs with coefficients ``A (m, J)``
    when every output shares the term widths ``w (m,)``: the kernel values are computed once for all
    outputs and each of the ``d_in (d_in + 1) / 2`` distinct entries is one GEMM ``(p, m) @ (m, J)``
    (2-3x faster than per-output stacks; keep ``p * m`` cache-sized, ``_norms_at`` does).

    Per term ``a k (w^2 dd^T - w I)`` as ``a (w k) (sqrt(w) d)(sqrt(w) d)^T``: ``w^2`` alone overflows
    for ``w > 1e154``."""
    p, d = P.shape
    delta = P[:, None, :] - C[None]  # (p, m, d)
    wk = w * _kernel(w * np.einsum("pmd,pmd->pm", delta, delta))  # (p, m)
    scaled = np.moveaxis(delta * np.sqrt(w)[None, :, None], 2, 0)  # (d, p, m)
    H = np.empty((p, A.shape[1], d, d))
    for e in range(d):  # loops over the input dimensions (4), not over points or terms
        weighted = scaled[e] * wk
        for f in range(e, d):
            H[:, :, e, f] = H[:, :, f, e] = (weighted * scaled[f]) @ A
    H -= (wk @ A)[:, :, None, None] * np.eye(d)
    return H


def _spectral_norms(H: np.ndarray) -> np.ndarray:
    """Largest ``|eigenvalue|`` of each symmetric ``H (..., d, d)``: one batched eigvalsh (no
    eigenvectors: they cost ~70% more and only the reported point needs one).

    A Wolkowicz-Styan bound (``|lambda| <= |tr/d| + sqrt(d-1) ||H - tr/d I||_F / sqrt(d)``) to skip
    candidates that cannot beat their climb was tried: it skipped ~9% of them and cost more than it
    saved; so did a batched Cholesky test of ``v I -+ H`` (as slow as eigvalsh at 4x4).
    """
    return np.abs(np.linalg.eigvalsh(H)).max(axis=-1)


def _directional(
    C: np.ndarray, a: np.ndarray, w: np.ndarray, P: np.ndarray, U: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Largest ``|second derivative|`` over unit directions ``U (k, d_in)`` at ``P (..., d_in)`` of the
    outputs given by ``a, w (..., m)``, and the index into ``U`` attaining it."""
    delta = P[..., None, :] - C  # (..., m, d_in)
    sq = np.einsum("...md,...md->...m", delta, delta)
    akw = a * w * _kernel(w * sq)
    # w^2 (u.d)^2 as (a w k) * (w (u.d)^2): w^2 alone overflows for w > 1e154 (inf * 0 = NaN).
    proj2 = np.matmul(delta * np.sqrt(w)[..., None], U.T) ** 2  # (..., m, k)
    vals = np.abs(np.matmul(akw[..., None, :], proj2)[..., 0, :] - akw.sum(axis=-1)[..., None])
    best = np.argmax(vals, axis=-1)
    return np.take_along_axis(vals, best[..., None], axis=-1)[..., 0], best


def _direction_at(C: np.ndarray, a: np.ndarray, w: np.ndarray, x: np.ndarray, U: np.ndarray | None) -> np.ndarray:
    """The unit direction of largest ``|second derivative|`` at one point ``x`` for one output."""
    if U is not None:
        return U[int(_directional(C, a, w, x, U)[1])].copy()
    ev, vec = np.linalg.eigh(_hessian_stack(C, a, w, x))
    return vec[:, int(np.argmax(np.abs(ev)))].copy()


def _nearest_pairs(C: np.ndarray, sig: np.ndarray, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique pairs ``i < j`` where ``j`` is among ``i``'s ``neighbours`` nearest centres (or ``i`` among
    ``j``'s) and within 4 sigma of each other (the wider term's sigma).

    Blocked over rows (``(rows, m)`` distances at a time, ~8 MB): memory O(m) per row block, time
    O(m^2) in total and no sort of whole rows. Ties at the k-th distance go to the lower index,
    so the pairs do not depend on the sort algorithm (numpy's default sort is not stable).
    """
    m = C.shape[0]
    k = min(neighbours, m - 1)
    rows = max(1, _CHUNK_ELEMENTS // max(m, 1))
    found_i, found_j = [], []
    for s in range(0, m, rows):  # a loop over blocks of centres, not centres
        d = np.sqrt(_sqdist(C[s : s + rows], C))  # (b, m)
        b = d.shape[0]
        d[np.arange(b), np.arange(s, s + b)] = np.inf
        r, c = np.nonzero(_k_smallest(d, k))
        r = r + s
        keep = d[r - s, c] < 4.0 * np.maximum(sig[r], sig[c])
        found_i.append(np.minimum(r, c)[keep])
        found_j.append(np.maximum(r, c)[keep])
    codes = np.unique(np.concatenate(found_i) * m + np.concatenate(found_j))
    return codes // m, codes % m


def _k_smallest(d: np.ndarray, k: int) -> np.ndarray:
    """``(b, m)`` bool: each row's ``k`` smallest entries, ties at the k-th value going to the lower
    column (what a stable sort's first ``k`` are), in O(m) per row (no full sort)."""
    kth = np.partition(d, k - 1, axis=1)[:, k - 1 : k]
    less, tie = d < kth, d == kth
    room = k - less.sum(axis=1, keepdims=True)
    return less | (tie & (np.cumsum(tie, axis=1) <= room))


def _start_points(C: np.ndarray, W: np.ndarray, neighbours: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Centres plus midpoints of close pairs (each centre's ``neighbours`` nearest within 4 sigma),
    where sums of terms peak, and a step scale for each (the narrowest sigma involved)."""
    sig = 1.0 / np.sqrt(W.min(axis=1))  # each term's widest reach
    h = 1.0 / np.sqrt(W.max(axis=1))  # each term's narrowest reach: step scale
    if C.shape[0] < 2:
        return C, h
    i, j = _nearest_pairs(C, sig, neighbours)
    return np.concatenate([C, 0.5 * (C[i] + C[j])]), np.concatenate([h, np.minimum(h[i], h[j])])


#: Terms with ``0.5 * w * |x - c|^2`` above this are left out of a curvature evaluation at ``x``: their
#: Hessian is below ``|a| w exp(-40) (80 + 1)``, about 3e-16 of the term's own curvature.
_NEGLIGIBLE_EXPONENT = 40.0


def _norms_at(C: np.ndarray, A: np.ndarray, W: np.ndarray, P: np.ndarray, joints: np.ndarray,
              U: np.ndarray | None, shared: bool = False) -> np.ndarray:
    """``(p, J)`` largest ``|second derivative|`` (all directions, or along ``U``) of the outputs
    ``joints`` at ``P (p, d_in)``: blocked so that ``(block, J, m, d_in)`` stays ~32 MB, each block
    over the terms that are not negligible there (``_NEGLIGIBLE_EXPONENT``). Points are taken in
    order of their projection on the centres' main axis, so a block is a slab of the input space
    and its terms are the ones within reach of that slab. ``shared``: every output has the same
    width per term (``W`` columns equal: vector mode, fixed width), computed once for all."""
    p, m = P.shape[0], C.shape[0]
    out = np.zeros((p, joints.size))
    if p == 0 or m == 0:
        return out
    if shared:  # each GEMM (rows, m) @ (m, J) small enough for one thread (_SHARED_BLOCK)
        rows = max(1, _SHARED_BLOCK // (m * joints.size))
    else:
        rows = max(1, (4 * _CHUNK_ELEMENTS) // (joints.size * m * C.shape[1]))
    order = np.arange(p)
    if p > rows and m > 1:  # several blocks: make each a slab along the centres' main axis
        axis = np.linalg.svd(C - C.mean(axis=0), full_matrices=False)[2][0]
        order = np.argsort(P @ axis, kind="stable")
    w_min = W[:, 0] if shared else W.min(axis=1)
    for s in range(0, p, rows):  # a loop over blocks of points
        idx = order[s : s + rows]
        near = np.flatnonzero((0.5 * w_min * _sqdist(P[idx], C).min(axis=0)) <= _NEGLIGIBLE_EXPONENT)
        if near.size == 0:
            continue
        c, a_j, w_j = C[near], A[near][:, joints].T, W[near][:, joints].T  # (J, m')
        if U is None and shared:
            out[idx] = _spectral_norms(_hessians_shared_width(c, a_j.T, w_j[0], P[idx]))
        elif U is None:
            out[idx] = _spectral_norms(_hessian_stack(c, a_j, w_j, P[idx][:, None, :]))
        else:
            out[idx] = _directional(c, a_j, w_j, P[idx][:, None, :], U)[0]
    return out


def local_curvature(learner: OffsetLearner, term: int = -1, neighbours: int = 1) -> float:
    """The achieved curvature of ``o`` near one term (default: the newest), in all directions.

    Measured, over all terms, at the term's centre and at the midpoints with its ``neighbours``
    nearest other centres within 4 sigma (ties to the older term), where sums of close terms peak,
    without a local search: exact for an isolated term, a lower bound of the peak near it
    otherwise. Cost O(m) for m terms, so a report after every example keeps training linear per
    example; ``curvature_report`` is the global, searched measurement.
    """
    C, A, W = _terms(learner)
    m = C.shape[0]
    if m == 0:
        return 0.0
    t = term % m
    joints = np.flatnonzero(np.any(A != 0.0, axis=0))
    if joints.size == 0:
        return 0.0
    P = C[t : t + 1]
    if m > 1:
        sig = 1.0 / np.sqrt(W.min(axis=1))
        d = np.sqrt(_sqdist(C[t : t + 1], C))[0]
        d[t] = np.inf
        k = min(neighbours, m - 1)
        nearest = np.argsort(d, kind="stable")[:k]
        nearest = nearest[d[nearest] < 4.0 * np.maximum(sig[t], sig[nearest])]
        P = np.concatenate([P, 0.5 * (C[t] + C[nearest])])
    return float(_norms_at(C, A, W, P, joints, None, shared=not learner.policy.per_joint).max())


def curvature_report(
    learner: OffsetLearner,
    points: np.ndarray | None = None,
    directions: np.ndarray | None = None,
    *,
    search: bool = True,
    refine: int = 12,
    max_iterations: int = 200,
) -> CurvatureReport:
    """The achieved maximum curvature of ``o``, measured analytically (not assumed).

    ``points (p, d_in)``: where to look (default: the centres and the midpoints of close centres,
    where sums of terms peak). ``directions (k, d_in)``: along which (default: ALL directions, via
    the Hessian's spectral norm). Every (point, output joint) is evaluated; with ``search`` the
    ``refine`` most promising ones and the best one of each joint are then climbed by a pattern
    search (steps along +-axes and +-directions, grown on success, halved on failure down to 1e-4
    of the local sigma: ~1e-8 relative in the value), so the peaks of close centres' sums are found.
    It is a local search: the value is a lower bound of the global maximum, exact for isolated
    terms (peak at the centre) and for the pairs of CONVENTIONS section 1. Cost: one Hessian per
    (start, joint) plus ~50-100 iterations of ``2 * (d_in + k)`` evaluations per refined search;
    the eigenvalues (no eigenvectors) of all of a step's candidates are one batched call, and the
    direction is decomposed once, at the reported point.
    """
    policy = learner.policy
    bound = policy.curvature if isinstance(policy, FixedCurvature) else None
    d_in, d_out = learner.n_inputs or 1, learner.n_outputs or 1
    C, A, W = _terms(learner)
    U = None if directions is None else _as_directions(learner, directions)
    if C.shape[0] == 0:
        zero = np.zeros(d_in)
        return CurvatureReport(0.0, np.zeros(d_out), 0, zero, zero, bound, 0)
    if points is None:
        P, h = _start_points(C, W)
        P, first, inverse = np.unique(P, axis=0, return_index=True, return_inverse=True)
        h_min = np.full(P.shape[0], np.inf)
        np.minimum.at(h_min, inverse.ravel(), h)  # repeated centres (examples at one frame) count once
        h = h_min
    else:
        P = _as_points(learner, points)
        h = np.full(P.shape[0], float(np.median(1.0 / np.sqrt(W.max(axis=1)))))
    joints = np.flatnonzero(np.any(A != 0.0, axis=0))  # zero outputs have zero curvature
    per_joint = np.zeros(d_out)
    if joints.size == 0:
        return CurvatureReport(0.0, per_joint, 0, P[0].copy(), np.eye(d_in)[0], bound, P.shape[0])
    # One candidate per (start, joint), start-major: (n, J) raveled.
    val = _norms_at(C, A, W, P, joints, U, shared=not learner.policy.per_joint).ravel()
    pts = np.repeat(P, joints.size, axis=0)
    jj = np.tile(joints, P.shape[0])
    if search:
        chosen = _most_promising(val, jj, refine)
        pts, jj, val = pts[chosen], jj[chosen], val[chosen]
        _pattern_search(C, A, W, U, pts, jj, 0.25 * np.repeat(h, joints.size)[chosen], val, max_iterations)
    np.maximum.at(per_joint, jj, val)
    top = int(np.argmax(val))
    j = int(jj[top])
    direction = _direction_at(C, A[:, j], W[:, j], pts[top], U)
    return CurvatureReport(float(val[top]), per_joint, j, pts[top].copy(), direction, bound, P.shape[0])


def _most_promising(val: np.ndarray, jj: np.ndarray, refine: int) -> np.ndarray:
    """Indices of the ``refine`` largest values plus the largest of every joint."""
    top = np.argsort(-val, kind="stable")[:refine]
    order = np.lexsort((-val, jj))  # by joint, then by value descending
    first = order[np.r_[True, jj[order][1:] != jj[order][:-1]]]
    return np.unique(np.concatenate([top, first]))


def _pattern_search(
    C: np.ndarray, A: np.ndarray, W: np.ndarray, U: np.ndarray | None, pts: np.ndarray,
    jj: np.ndarray, step: np.ndarray, val: np.ndarray, max_iterations: int,
) -> None:
    """Climb every (point, joint) in place: try +-moves, take the best improvement, else halve.

    All active climbs step together: their ``q`` candidates form one ``(active, q)`` batch. ``val``
    holds each climb's value at ``pts``; directions are not tracked (see ``_direction_at``).
    """
    d_in = pts.shape[1]
    moves = np.eye(d_in) if U is None else np.concatenate([np.eye(d_in), U])
    moves = np.concatenate([moves, -moves])  # (q, d_in)
    a_s, w_s = A[:, jj].T, W[:, jj].T  # (n, m): each climb's output
    h_min = 4e-4 * step  # 1e-4 of the local sigma (steps start at sigma/4)
    for _ in range(max_iterations):
        active = np.flatnonzero(step > h_min)
        if active.size == 0:
            break
        cand = pts[active, None, :] + step[active, None, None] * moves[None]  # (active, q, d_in)
        a, w = a_s[active, None, :], w_s[active, None, :]
        if U is None:
            cv = _spectral_norms(_hessian_stack(C, a, w, cand))
        else:
            cv = _directional(C, a, w, cand, U)[0]
        best = np.argmax(cv, axis=1)
        bv = cv[np.arange(active.size), best]
        better = bv > val[active]
        mv, st = active[better], active[~better]
        pts[mv] = cand[better, best[better]]
        val[mv] = bv[better]
        step[mv] *= 1.5  # a successful direction: stride out
        step[st] *= 0.5


def max_curvature(
    learner: OffsetLearner,
    points: np.ndarray | None = None,
    directions: np.ndarray | None = None,
    *,
    search: bool = True,
) -> float:
    """Largest ``|second derivative|`` of any output of ``o`` along ``directions`` around ``points``.

    See ``curvature_report`` for the defaults and the search; this returns its ``value``.
    """
    return curvature_report(learner, points, directions, search=search).value
