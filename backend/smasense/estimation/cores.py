"""The per-tick arithmetic of every family, written once.

The live evaluator (``evaluator.py``) calls these functions; the exported Python module carries
their source text (``codegen.py`` copies it with ``inspect.getsource``), so the two run the same
lines. Plain floats and lists only, no imports beyond ``math``: the exported module has no
dependencies. The C header (``codegen.py``) is the same arithmetic in C, tested against these.

Each family's core takes the feature vector and that family's tables, prepared once per model
(``tables`` in ``evaluator.py``; written as constants into the export).
"""

import math


def finite(v):
    """A value an estimate can use: not missing (None), not NaN, not infinite."""
    return v is not None and v == v and v not in (math.inf, -math.inf)


def play_step(p, d, radii):
    """Advance the play operators' state ``p`` (a list; empty before the first value) by the
    finite driver value ``d``; their outputs ``h = (d - p) / r``."""
    if not p:
        p.extend([d] * len(radii))
    out = []
    for j, r in enumerate(radii):
        q = min(d + r, max(d - r, p[j]))
        p[j] = q
        out.append((d - q) / r)
    return out


def estimate(values, inputs, play, state, core):
    """One tick: the play-operator features (``play`` is (driver, radii) or None; ``state`` moves
    whenever the driver is finite), then ``core`` on the inputs and those features; None when
    the driver or an input is missing."""
    h = []
    if play is not None:
        d = values.get(play[0])
        if not finite(d):
            return None
        h = play_step(state, d, play[1])
    x = []
    for name in inputs:
        v = values.get(name)
        if not finite(v):
            return None
        x.append(float(v))
    return core(x + h)


def poly_core(x, center, scale, regimes):
    """The first regime whose strict bounds hold: sum of w * prod z_i^k (z the scaled features);
    ``regimes``: [(bounds [(i, lt, gt)], terms [(w, [(i, k)])])]. None when no regime holds."""
    z = [(v - c) / s for v, c, s in zip(x, center, scale)]
    for bounds, terms in regimes:
        if all((lt is None or x[i] < lt) and (gt is None or x[i] > gt) for i, lt, gt in bounds):
            total = 0.0
            for w, factors in terms:
                for i, k in factors:
                    w *= z[i] ** k
                total += w
            return total
    return None


def gbm_core(x, baseline, trees):
    """The baseline plus each tree's leaf (``x[feature] <= threshold`` goes left)."""
    total = baseline
    for feature, threshold, left, right, leaf, value in trees:
        n = 0
        while not leaf[n]:
            n = left[n] if x[feature[n]] <= threshold[n] else right[n]
        total += value[n]
    return total


def mlp_core(x, center, scale, layers, y_center, y_scale):
    """Dense layers on the standardised features, tanh between them, a linear output."""
    a = [(v - c) / s for v, c, s in zip(x, center, scale)]
    last = len(layers) - 1
    for k, (W, b) in enumerate(layers):
        out = list(b)
        for i, ai in enumerate(a):
            row = W[i]
            for j in range(len(out)):
                out[j] += ai * row[j]
        a = out if k == last else [math.tanh(v) for v in out]
    return y_center + y_scale * a[0]
