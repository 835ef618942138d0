"""Polynomial estimators: the paper's ``L(x, m)`` features, scaled least squares, regimes.

Pure functions on arrays. Inputs are standardised before the monomials are formed
(``z = (x - center)/scale``): raw monomials such as T^3 in degC give design matrices with condition
numbers near 1e12, where the normal equations lose the least-squares optimum. The fit then uses
an SVD-based solver (``numpy.linalg.lstsq``) on the well-conditioned matrix.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


class FitError(ValueError):
    pass


class TooManyTerms(FitError):
    """The data cannot determine the polynomial's terms (fewer samples than terms, or an input that does not
    vary enough for its degree): a lower degree can fit where this one cannot."""


def monomial_exponents(n_inputs: int, degree: int) -> np.ndarray:
    """All exponent vectors of total degree <= ``degree``, shape (n_terms, n_inputs).

    Ordered by total degree, then lexicographically descending (``1, x1, x2, x1^2, x1 x2, x2^2, ...``),
    the order of scikit-learn's PolynomialFeatures.
    """
    if n_inputs < 1:
        raise FitError("at least one input is needed")
    if degree < 1:
        raise FitError("degree must be >= 1")
    rows = [np.zeros(n_inputs, dtype=int)]
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(n_inputs), d):
            e = np.zeros(n_inputs, dtype=int)
            for i in combo:
                e[i] += 1
            rows.append(e)
    return np.array(rows)


def term_exponents(inputs: list[str], degree: int, linear_in=()) -> np.ndarray:
    """The monomials of total degree <= ``degree``, those named in ``linear_in`` at most to the first power."""
    exps = monomial_exponents(len(inputs), degree)
    capped = [i for i, name in enumerate(inputs) if name in linear_in]
    return exps[np.all(exps[:, capped] <= 1, axis=1)] if capped else exps


def features(Z: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    """Design matrix ``prod_i z_i ** e_ji`` for each sample and term, shape (n_samples, n_terms)."""
    Z = np.asarray(Z, dtype=float)
    out = np.ones((Z.shape[0], len(exponents)))
    max_e = int(exponents.max()) if exponents.size else 0
    powers = [np.ones_like(Z)]
    for _ in range(max_e):
        powers.append(powers[-1] * Z)
    for j, e in enumerate(exponents):
        for i, k in enumerate(e):
            if k:
                out[:, j] *= powers[k][:, i]
    return out


@dataclass(frozen=True)
class Scaling:
    center: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, X: np.ndarray) -> "Scaling":
        X = np.asarray(X, dtype=float)
        center = X.mean(axis=0)
        scale = X.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)   # a constant input stays as it is
        return cls(center, scale)

    def apply(self, X: np.ndarray) -> np.ndarray:
        return (np.asarray(X, dtype=float) - self.center) / self.scale


@dataclass(frozen=True)
class Regime:
    """``when``: {input: {"lt": v} | {"gt": v} | both}; ``None`` always holds. Bounds are strict."""

    name: str
    when: dict | None
    exponents: np.ndarray
    weights: np.ndarray

    def holds(self, X: np.ndarray, inputs: list[str]) -> np.ndarray:
        X = np.atleast_2d(X)
        ok = np.ones(X.shape[0], dtype=bool)
        for name, bounds in (self.when or {}).items():
            x = X[:, inputs.index(name)]
            if "lt" in bounds:
                ok &= x < bounds["lt"]
            if "gt" in bounds:
                ok &= x > bounds["gt"]
        return ok


@dataclass(frozen=True)
class PolyModel:
    inputs: list[str]
    degree: int
    scaling: Scaling
    regimes: list[Regime]

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Predictions for rows of unscaled inputs, shape (n_samples,): the first regime that holds applies."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        Z = self.scaling.apply(X)
        out = np.full(X.shape[0], np.nan)
        todo = np.ones(X.shape[0], dtype=bool)
        for regime in self.regimes:
            m = todo & regime.holds(X, self.inputs)
            if m.any():
                out[m] = features(Z[m], regime.exponents) @ regime.weights
            todo &= ~m
        return out


def lstsq_weights(Phi: np.ndarray, y: np.ndarray) -> np.ndarray:
    if Phi.shape[0] <= Phi.shape[1]:
        raise TooManyTerms(f"{Phi.shape[0]} samples for {Phi.shape[1]} polynomial terms: the fit is underdetermined")
    w, _res, rank, _sv = np.linalg.lstsq(Phi, y, rcond=None)
    if rank < Phi.shape[1]:
        raise TooManyTerms(f"the design matrix has rank {rank} < {Phi.shape[1]} terms: an input does not vary enough "
                           "for this degree")
    if not np.all(np.isfinite(w)):
        raise FitError("the fit produced non-finite weights")
    return w


def training_arrays(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``X`` (2-D) and ``y`` as floats, checked: the same number of samples, all finite (FitError)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    y = np.asarray(y, dtype=float)
    if X.shape[0] != y.shape[0]:
        raise FitError("X and y have different numbers of samples")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise FitError("inputs and target must be finite (drop missing samples first)")
    return X, y


PAPER_COLD = {"T": {"lt": 100.0}, "R": {"gt": 1.7}}


def regime_bounds(inputs: list[str], cold: dict | None = None) -> dict | None:
    """The cold-regime bounds restricted to the inputs present (None when none of them is)."""
    cold = cold or PAPER_COLD
    present = {k: v for k, v in cold.items() if k in inputs}
    return present or None


def fit_poly(X: np.ndarray, y: np.ndarray, inputs: list[str], degree: int, *,
             cold: dict | None = None, min_regime_samples: int | None = None,
             linear_in: list[str] | tuple = ()) -> PolyModel:
    """Least-squares polynomial of total degree <= ``degree``; with ``cold`` bounds, two regimes.

    Inputs named in ``linear_in`` appear with exponent at most 1 (the history family's play features,
    which saturate at +-1, where their squares would be the constant term).

    The cold regime is fitted on the samples where every bound holds, the fallback (``when: null``)
    on the others. Raises FitError on too little data, rank deficiency or non-finite input.
    """
    X, y = training_arrays(X, y)
    exps = term_exponents(list(inputs), degree, linear_in)
    scaling = Scaling.fit(X)
    Z = scaling.apply(X)
    if cold is None:
        return PolyModel(
            list(inputs), degree, scaling, [Regime("all", None, exps, lstsq_weights(features(Z, exps), y))]
        )
    need = min_regime_samples or 2 * len(exps)
    cold_regime = Regime("cold", cold, exps, np.zeros(len(exps)))
    m = cold_regime.holds(X, list(inputs))
    if m.sum() < need or (~m).sum() < need:
        raise FitError(f"regime split leaves {int(m.sum())} cold and {int((~m).sum())} hot samples; "
                       f"each needs at least {need} (use regimes: none)")
    w_cold = lstsq_weights(features(Z[m], exps), y[m])
    w_hot = lstsq_weights(features(Z[~m], exps), y[~m])
    return PolyModel(list(inputs), degree, scaling,
                     [Regime("cold", cold, exps, w_cold), Regime("hot", None, exps, w_hot)])
