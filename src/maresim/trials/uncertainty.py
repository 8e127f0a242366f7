"""What the trials determine, and how well: the uncertainty of an output-error estimate (issue 21, section 3).

From the Jacobian J of the weighted residuals r (each sample's misfit over its channel's noise) with respect to
the scaled parameters at the optimum:

- the information matrix F = J^T J; the covariance is the sandwich over the multiple-shooting windows (the
  residuals of one window are correlated: a window starts from a noisy measured state, whose error the whole
  window carries; those of two windows are not), each window's score J_w^T r_w corrected for its leverage
  (CR2, Bell and McCaffrey 2002: :func:`_window_sandwich`). Where fewer windows than ``MINIMUM_WINDOWS`` per
  parameter, the plain s^2 F^-1 (s^2 = r^T r / (N - p)) is used. The intervals are estimate +- t s.e. with
  Student's t at Satterthwaite's degrees of freedom of each variance, (sum_w a_w)^2 / sum_w a_w^2, a_w the
  share of window w (F^-1 F_w F^-1) in it (at most G - 1): a parameter that few windows see gets a wide t
  (or at the samples' degrees of freedom for the plain covariance);
- the correlation matrix, and the condition number and weakest directions (eigenvectors of the smallest
  eigenvalues) of the normalised information matrix D^-1/2 F D^-1/2, D = diag(F);
- the flags (docs/trials.md): a parameter is **undetermined** when its standard error exceeds
  ``FLAG_RELATIVE_STD`` of its size (the larger of |estimate| and |initial value|), or when no trial excites
  it (a zero column of J, or a direction F does not see); a parameter whose correlation with an undetermined
  one exceeds ``FLAG_CORRELATION`` in magnitude is flagged with it (it is known only together with it); and the
  parameters of a weak direction of the normalised information matrix (eigenvalue below ``WEAK_EIGENVALUE``,
  components from ``WEAK_COMPONENT``) are flagged together, however small their standard errors. Each
  group of flagged parameters comes with the combinations of them the trials do determine: the eigenvectors of
  their covariance (in units of each one's size) whose standard error is within ``FLAG_RELATIVE_STD`` and within
  ``DETERMINED_RATIO`` of the worst combination's, written
  in the parameters' own units (``X_u + 1.02 X_uu``: from a trial at one speed u0 the damping X_u + X_uu |u0|).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: A standard error above this fraction of a parameter's size flags it (its 95 % interval spans about +-50 %).
FLAG_RELATIVE_STD = 0.25
#: A correlation with a flagged parameter beyond this flags a parameter with it.
FLAG_CORRELATION = 0.95
#: An eigenvalue of the normalised information matrix below this is a weak direction: the parameters with a
#: component of at least WEAK_COMPONENT in it are flagged together (a combination of them is known at least
#: 30 times less well than each would be alone: a correlation of 0.999 between two).
WEAK_EIGENVALUE, WEAK_COMPONENT = 1e-3, 0.3
#: A combination of a flagged group is determined when its standard error is also within this fraction of the
#: group's worst combination's (the weak direction itself is never listed as determined).
DETERMINED_RATIO = 0.1
#: Eigenvalues of F below this fraction of the largest are directions the trials do not see at all.
NULL_TOLERANCE = 1e-12
#: Windows per free parameter below which the plain covariance replaces the windows' sandwich.
MINIMUM_WINDOWS = 3
#: How many of the weakest directions are reported, and the smallest component shown in one.
WEAKEST_SHOWN, COMPONENT_SHOWN = 3, 0.1


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    std: np.ndarray
    half_width: np.ndarray
    relative_std: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    condition: float
    weakest: list[dict[str, Any]]
    flagged: list[dict[str, Any]]
    method: str


def uncertainty_of(names: Sequence[str], estimate: np.ndarray, initial: np.ndarray, scale: np.ndarray,
                   jacobian: np.ndarray, residual: np.ndarray, clusters: np.ndarray, nuisance: int = 0) -> Uncertainty:
    """The uncertainty of ``estimate`` (module docstring); ``jacobian`` is with respect to estimate / scale
    (the nuisance variables, ``nuisance`` of them, projected out), ``clusters`` the window of each residual."""
    from scipy.stats import t as student

    samples, count = jacobian.shape
    information = jacobian.T @ jacobian
    eigenvalues, vectors = np.linalg.eigh(information)
    largest = max(float(eigenvalues[-1]), 1e-300)
    seen = eigenvalues > NULL_TOLERANCE * largest
    inverse = (vectors[:, seen] / eigenvalues[seen]) @ vectors[:, seen].T
    unseen = np.sum(vectors[:, ~seen] ** 2, axis=1) > 1e-9  # a parameter with a part in a direction not seen
    windows = np.unique(clusters)
    window_dof = None
    if len(windows) >= MINIMUM_WINDOWS * count:
        scaled, window_information = _window_sandwich(jacobian, residual, np.searchsorted(windows, clusters),
                                                      len(windows), eigenvalues[seen], vectors[:, seen])
        window_share = np.einsum("ij,wjk,kl->wil", inverse, window_information, inverse)

        def window_dof(direction: np.ndarray) -> float:
            """Satterthwaite's degrees of freedom of a direction's sandwich variance: its windows' shares."""
            share = np.einsum("i,wij,j->w", direction, window_share, direction)
            total = float(np.sum(share ** 2))
            return float(np.clip(np.sum(share) ** 2 / total, 1.0, len(windows) - 1)) if total > 0 else 1.0

        dof = np.array([window_dof(np.eye(count)[k]) for k in range(count)])
        method = f"sandwich over {len(windows)} windows (CR2, Satterthwaite degrees of freedom)"
    else:
        variance = float(residual @ residual) / max(samples - count - nuisance, 1)
        scaled = variance * inverse
        dof, method = np.full(count, max(samples - count - nuisance, 1)), "plain (residual variance x F^-1)"
    covariance = scaled * np.outer(scale, scale)
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    std[unseen] = math.inf
    size = np.maximum(np.maximum(np.abs(estimate), np.abs(initial)), 1e-300)
    relative = std / size
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = covariance / np.outer(std, std)
    correlation[~np.isfinite(correlation)] = np.nan
    np.fill_diagonal(correlation, 1.0)
    half_width = student.ppf(0.975, dof) * std

    def quantile_of(combination: np.ndarray) -> float:
        """Student's 97.5 % quantile for a combination of the parameters (in their own units)."""
        return float(student.ppf(0.975, dof[0] if window_dof is None else window_dof(combination * scale)))
    condition, weakest = _weakest(names, information)
    weak = [{names.index(name) for name, component in direction["direction"].items()
             if abs(component) >= WEAK_COMPONENT} for direction in weakest if direction["eigenvalue"] < WEAK_EIGENVALUE]
    flagged = _flags(names, estimate, covariance, relative, correlation, unseen, size,
                     quantile_of, weak)
    return Uncertainty(std, half_width, relative, covariance, correlation, condition, weakest, flagged, method)


def _window_sandwich(jacobian: np.ndarray, residual: np.ndarray, window: np.ndarray, windows: int,
                     eigenvalues: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sandwich covariance over windows with each window's score corrected for its leverage (CR2, Bell and
    McCaffrey 2002): F^-1 S_w, S_w = F^1/2 (I - F^-1/2 F_w F^-1/2)^-1/2 F^-1/2 J_w^T r_w, summed as outer
    products (F_w = J_w^T J_w: a window that carries much of a direction's information has its residuals in that
    direction taken up by the fit, and its plain score would understate the variance); and the F_w, (windows,
    p, p). ``eigenvalues``, ``vectors``: F's, of the directions seen."""
    count = jacobian.shape[1]
    information = np.zeros((windows, count, count))
    scores = np.zeros((windows, count))
    order = np.argsort(window, kind="stable")
    bounds = np.searchsorted(window[order], np.arange(windows + 1))
    for w in range(windows):
        rows = order[bounds[w]:bounds[w + 1]]
        information[w] = jacobian[rows].T @ jacobian[rows]
        scores[w] = jacobian[rows].T @ residual[rows]
    root = vectors / np.sqrt(eigenvalues)  # F^-1/2 restricted to the directions seen, in their coordinates
    meat = np.zeros((count, count))
    for w in range(windows):
        leverage, basis = np.linalg.eigh(root.T @ information[w] @ root)
        shrink = np.maximum(1.0 - leverage, 1e-12) ** -0.5
        adjusted = root @ (basis * shrink) @ basis.T @ (root.T @ scores[w])  # F^-1 S_w
        meat += np.outer(adjusted, adjusted)
    return meat, information


def _weakest(names: Sequence[str], information: np.ndarray) -> tuple[float, list[dict[str, Any]]]:
    diagonal = np.diag(information)
    excited = diagonal > 0.0
    if not excited.any():
        return math.inf, []
    root = np.sqrt(diagonal[excited])
    normalised = information[np.ix_(excited, excited)] / np.outer(root, root)
    eigenvalues, vectors = np.linalg.eigh(normalised)
    condition = float(eigenvalues[-1] / eigenvalues[0]) if eigenvalues[0] > 0 else math.inf
    chosen = [name for name, flag in zip(names, excited) if flag]
    weakest = [{"eigenvalue": float(eigenvalues[k]),
                "direction": {name: float(vectors[i, k]) for i, name in enumerate(chosen)
                              if abs(vectors[i, k]) >= COMPONENT_SHOWN}}
               for k in range(min(WEAKEST_SHOWN, len(eigenvalues)))]
    weakest += [{"eigenvalue": 0.0, "direction": {name: 1.0}} for name, flag in zip(names, excited) if not flag]
    return condition, weakest


def _flags(names, estimate, covariance, relative, correlation, unseen, size, quantile_of, weak) -> list[dict[str, Any]]:
    undetermined = (relative > FLAG_RELATIVE_STD) | unseen
    groups: list[set[int]] = []
    candidates = [{int(i)} | {int(j) for j in range(len(names)) if j != i and np.isfinite(correlation[i, j])
                              and abs(correlation[i, j]) > FLAG_CORRELATION} for i in np.flatnonzero(undetermined)]
    for group in candidates + [set(direction) for direction in weak if direction]:
        merged = [g for g in groups if g & group]
        for g in merged:
            groups.remove(g)
            group |= g
        groups.append(group)
    result = []
    for group in groups:
        members = sorted(group)
        reasons = []
        for i in members:
            if unseen[i]:
                reasons.append(f"{names[i]}: no trial excites it")
            elif relative[i] > FLAG_RELATIVE_STD:
                reasons.append(f"{names[i]}: standard error {relative[i]:.0%} of its size "
                               f"(flagged above {FLAG_RELATIVE_STD:.0%})")
            else:
                partners = [j for j in members if j != i and np.isfinite(correlation[i, j])]
                strongest = max(partners, key=lambda j: abs(correlation[i, j]), default=None)
                reasons.append(f"{names[i]}: in a weak direction of the information matrix" if strongest is None else
                               f"{names[i]}: correlation {correlation[i, strongest]:.4f} with {names[strongest]}")
        result.append({"parameters": [names[i] for i in members], "why": "; ".join(reasons),
                       "determined": _determined(names, members, estimate, covariance, unseen, size,
                                                 quantile_of)})
    return result


def _determined(names, members, estimate, covariance, unseen, size, quantile_of) -> list[dict[str, Any]]:
    """The combinations of ``members`` whose standard error is within FLAG_RELATIVE_STD (in units of size)."""
    seen = [i for i in members if not unseen[i]]
    if not seen:
        return []
    block = covariance[np.ix_(seen, seen)] / np.outer(size[seen], size[seen])
    variances, vectors = np.linalg.eigh(block)
    combinations = []
    for k in range(len(seen)):
        if not (len(seen) > 1 and variances[k] <= FLAG_RELATIVE_STD ** 2
                and variances[k] <= DETERMINED_RATIO ** 2 * variances[-1]):
            continue
        coefficients = vectors[:, k] / size[seen]  # in the parameters' own units
        lead = int(np.argmax(np.abs(vectors[:, k]) > 1e-3))  # the first parameter in it has coefficient 1
        coefficients = coefficients / coefficients[lead]
        coefficients[np.abs(vectors[:, k]) < 1e-3] = 0.0
        value = float(coefficients @ estimate[seen])
        std = float(math.sqrt(max(coefficients @ covariance[np.ix_(seen, seen)] @ coefficients, 0.0)))
        whole = np.zeros(len(names))
        whole[seen] = coefficients
        quantile = quantile_of(whole)
        combinations.append({
            "combination": _written(coefficients, [names[i] for i in seen]),
            "coefficients": {names[i]: float(c) for i, c in zip(seen, coefficients) if c != 0.0},
            "estimate": value, "std": std, "ci95": [value - quantile * std, value + quantile * std]})
    return combinations


def _written(coefficients: np.ndarray, names: Sequence[str]) -> str:
    text = ""
    for value, name in zip(coefficients, names):
        if value == 0.0:
            continue
        sign = "-" if value < 0 else "+"
        magnitude = "" if math.isclose(abs(value), 1.0, rel_tol=1e-9) else f"{abs(value):.4g} "
        text += (f" {sign} " if text else ("-" if value < 0 else "")) + f"{magnitude}{name}"
    return text
