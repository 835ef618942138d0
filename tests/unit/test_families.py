"""Estimator families: causal history features, one evaluator contract met by every path (numpy,
the loop's scalar evaluator, the exported Python module, gcc-compiled C), and memory learnt right."""

import importlib.util
import math
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smasense.estimation.codegen import to_c, to_python
from smasense.estimation.document import model_document, model_from_document
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.learned import fit_gbm, fit_mlp
from smasense.estimation.play import PlaySpec, play_features
from smasense.estimation.poly import fit_poly
from smasense.estimation.validation import cross_validate

SPEC = PlaySpec("T", (2.5, 7.5))


def hysteretic_set(n=6000, seed=0, dt=0.05, radius=6.0):
    """T ramps between random targets (minor loops included); y follows T *and* which way it last
    went: y = 0.02 (T - 30) + 0.4 h, with h a play operator of radius 6 degC: it needs memory."""
    rng = np.random.default_rng(seed)
    T, x, target = [], 40.0, 40.0
    while len(T) < n:
        if abs(x - target) < 0.5:
            target = rng.uniform(30.0, 110.0)
        x += np.sign(target - x) * rng.uniform(0.5, 3.0) * dt
        T.append(x)
    T = np.array(T)
    h = play_features(T, [radius])[:, 0]
    y = 0.02 * (T - 30.0) + 0.4 * h + rng.normal(0.0, 0.01, n)
    R = 1.9 - 0.003 * (T - 30.0) - 0.02 * h + rng.normal(0.0, 0.0005, n)
    return T, R, y, h


def fitted(family, T, R, y, inputs=("T",)):
    cols = {"T": T, "R": R}
    X = np.column_stack([cols[c] for c in inputs])
    spec = None if family == "poly" else SPEC
    if spec:
        X = np.column_stack([X, play_features(cols[spec.driver], spec.radii)])
    names = list(inputs) + (spec.names if spec else [])
    fit = {"poly": lambda a, b: fit_poly(a, b, names, 3),
           "history": lambda a, b: fit_poly(a, b, names, 3, linear_in=spec.names),
           "gbm": fit_gbm, "mlp": fit_mlp}[family]
    return fit, X, names, spec


# --- causality -----------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(20, 150), min_size=5, max_size=80), st.data())
def test_a_feature_at_tick_k_never_changes_when_later_samples_change(xs, data):
    x = np.array(xs)
    k = data.draw(st.integers(0, len(x) - 2))
    later = data.draw(st.lists(st.floats(-50, 300) | st.just(float("nan")), min_size=len(x) - k - 1,
                               max_size=len(x) - k - 1))
    changed = x.copy()
    changed[k + 1:] = later
    a, b = play_features(x, SPEC.radii), play_features(changed, SPEC.radii)
    np.testing.assert_array_equal(a[:k + 1], b[:k + 1])


def test_the_play_feature_is_rate_independent_and_bounded():
    t_fast = np.linspace(0, 100, 2001)              # 20 Hz
    t_slow = t_fast[::4]                            # 5 Hz, the same path
    path = lambda t: 60 + 30 * np.sin(2 * np.pi * t / 50)       # noqa: E731
    fast, slow = play_features(path(t_fast), [5.0])[::4], play_features(path(t_slow), [5.0])
    assert np.max(np.abs(fast - slow)) < 0.05, "the same path at 5 Hz and at 20 Hz gives the same state"
    assert np.all(np.abs(fast) <= 1.0 + 1e-12)


def test_a_missing_driver_keeps_the_state():
    from smasense.estimation.cores import estimate

    state: list[float] = []
    h = lambda T: estimate({"T": T}, ["T"], ("T", [5.0]), state, lambda f: f[1])     # noqa: E731  (the feature)
    assert h(None) is None and state == []                          # nothing yet: no state, no output
    assert h(50.0) == 0.0                                           # the first value starts at h = 0
    h(60.0)
    before = list(state)
    assert h(float("nan")) is None and state == before


# --- memory learnt right ------------------------------------------------------------------------
@pytest.mark.parametrize("family", ["history", "gbm", "mlp"])
def test_each_family_beats_poly_on_a_set_that_needs_memory_and_gets_the_branches_right(family):
    T, R, y, h = hysteretic_set()
    poly_fit, Xp, _, _ = fitted("poly", T, R, y)
    fit, X, _, _ = fitted(family, T, R, y)
    poly = cross_validate(Xp, y, poly_fit, folds=3)
    cv = cross_validate(X, y, fit, folds=3)
    assert cv.mae_N < 0.5 * poly.mae_N, (family, cv.mae_N, poly.mae_N)
    # the memory itself: on the heating branch (h = +1) and the cooling branch (h = -1) the errors are
    # small and unbiased; poly errs in opposite directions on the two
    for branch in (h > 0.99, h < -0.99):
        assert abs(np.mean(cv.predictions[branch] - y[branch])) < 0.05, family
    assert (
        np.mean(poly.predictions[h > 0.99] - y[h > 0.99])
        < -0.1
        < 0.1
        < np.mean(poly.predictions[h < -0.99] - y[h < -0.99])
    )


# --- one evaluator --------------------------------------------------------------------------------
def _document(family, model, names, spec, inputs=("T",)):
    return model_document(model, id=3, kind="no_contact", target="theta", classifier=None,
                          training={"run_ids": [1]}, validation={"folds": 3}, family=family, inputs=list(inputs),
                          play=spec)


def _load_py(text, tmp_path, name):
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


C_MAIN = r"""#include <stdio.h>
#include <math.h>
#include "model.h"
int main(void) {
    smasense_state_t s; smasense_reset(&s);
    double x[SMASENSE_N_INPUTS];
    char word[2][64];
    while (scanf("%63s %63s", word[0], word[1]) == 2) {
        for (int i = 0; i < SMASENSE_N_INPUTS; i++) sscanf(word[i], "%lf", &x[i]);
        for (int i = 0; i < SMASENSE_N_INPUTS; i++) if (word[i][0] == 'n') x[i] = NAN;
        double v = smasense_step(&s, x);
        if (isnan(v)) printf("nan\n"); else printf("%.17g\n", v);
    }
    return 0;
}
"""


def _c_outputs(doc, rows, tmp_path):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.fail("gcc is needed to check the C export")
    (tmp_path / "model.h").write_text(to_c(doc))
    (tmp_path / "main.c").write_text(C_MAIN)
    exe = tmp_path / "main"
    subprocess.run([gcc, "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c"), "-lm"],
                   check=True)
    text = "\n".join(" ".join("nan" if (v is None or v != v) else repr(float(v)) for v in r) for r in rows)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.split()
    return np.array([float(v) for v in out])


@pytest.mark.parametrize("family", ["poly", "history", "gbm", "mlp"])
def test_every_evaluator_path_gives_the_same_numbers(family, tmp_path):
    T, R, y, _ = hysteretic_set(3000, seed=4)
    fit, X, names, spec = fitted(family, T, R, y, inputs=("T", "R"))
    model = fit(X, y)
    doc = _document(family, model, names, spec, inputs=("T", "R"))
    # a recorded-like sequence with holes: a missing R (the driver T still moves the state), a missing T
    Tq, Rq = T[:800].copy(), R[:800].copy()
    Tq[100:105] = np.nan
    Rq[300:310] = np.nan
    Tq[500] = np.inf
    rows = list(zip(Tq.tolist(), Rq.tolist()))
    live = Evaluator(doc)
    scalar = np.array([np.nan if (v := live({"T": a, "R": b})) is None else v for a, b in rows])
    series = Evaluator(doc).series({"T": Tq, "R": Rq})
    py = _load_py(to_python(doc), tmp_path, f"m_{family}")
    est = py.Estimator()
    exported = np.array([np.nan if (v := est.step(T=None if a != a else a, R=None if b != b else b)) is None else v
                         for a, b in rows])
    c = _c_outputs(doc, rows, tmp_path)
    missing = np.isnan(scalar)
    assert missing[100:105].all() and missing[300:310].all() and missing[500] and missing.sum() == 16
    for other in (series, exported, c):
        np.testing.assert_array_equal(np.isnan(other), missing)
        np.testing.assert_allclose(other[~missing], scalar[~missing], rtol=1e-9, atol=1e-9)
    # and the document reproduces the fitted model on the full, hole-free series
    Xd = np.column_stack([T[:800], R[:800]] + ([play_features(T[:800], spec.radii)] if spec else []))
    np.testing.assert_allclose(model_from_document(doc).predict(Xd), model.predict(Xd), rtol=1e-9, atol=1e-9)
    if spec is None:
        assert py.predict(T=50.0, R=1.8) == pytest.approx(live({"T": 50.0, "R": 1.8}), rel=1e-12)
        assert py.predict(T=None, R=1.8) is None


def test_gbm_written_out_predicts_what_scikit_learn_predicts():
    from sklearn.ensemble import HistGradientBoostingRegressor

    from smasense.estimation.learned import GBM_PARAMS

    T, R, y, _ = hysteretic_set(2000, seed=5)
    X = np.column_stack([T, R])
    ours = fit_gbm(X, y).predict(X)
    theirs = HistGradientBoostingRegressor(**GBM_PARAMS).fit(X, y).predict(X)
    np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-12)


def test_a_poly_outside_its_regimes_is_missing_on_every_path(tmp_path):
    T, R, y, _ = hysteretic_set(2000, seed=6)
    model = fit_poly(np.column_stack([T, R]), y, ["T", "R"], 2)
    doc = _document("poly", model, ["T", "R"], None, inputs=("T", "R"))
    doc["regimes"][0]["when"] = {"T": {"lt": 100.0}}              # nothing covers T >= 100
    rows = [(50.0, 1.8), (120.0, 1.7)]
    live = Evaluator(doc)
    assert live({"T": 120.0, "R": 1.7}) is None and live({"T": 50.0, "R": 1.8}) is not None
    assert math.isnan(Evaluator(doc).series({"T": np.array([120.0]), "R": np.array([1.7])})[0])
    py = _load_py(to_python(doc), tmp_path, "m_regime")
    assert py.predict(T=120.0, R=1.7) is None
    c = _c_outputs(doc, rows, tmp_path)
    assert math.isnan(c[1]) and c[0] == pytest.approx(live({"T": 50.0, "R": 1.8}), rel=1e-9)


def test_gcc_compiled_c_equals_python_on_a_recorded_run(ezloophw_files, tmp_path):
    """The group's real recording (5 Hz, thermocouple T, camera theta): a history model of theta from T."""
    from smasense.datasets.ezloophw import group_rig_mapping
    from smasense.datasets.imports import import_dataset
    from smasense.estimation.registry import Registry
    from smasense.storage import Storage

    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    st = Storage(f"sqlite:///{tmp_path / 'r.db'}")
    rid = import_dataset(st, f.read_bytes(), f.name, mapping=group_rig_mapping("limb0_rev"))["id"]
    for family in ("history", "mlp"):
        m = Registry(st).fit(kind="no_contact", run_ids=[rid], inputs=["T"], degree=3, folds=3, shuffle=False,
                             T_max=None, regimes="none", target="theta", family=family)
        doc = st.get_model(m["id"])["document"]
        arrays = st.sample_arrays(rid)
        rows = [(v, 0.0) for v in arrays["T"].tolist()]            # the harness reads two columns; T is the one input
        c = _c_outputs(doc, rows, tmp_path)
        live = Evaluator(doc)
        py = _load_py(to_python(doc), tmp_path, f"rec_{family}")
        est = py.Estimator()
        ours = np.array([np.nan if (v := live({"T": a})) is None else v for a, _ in rows])
        exported = np.array([np.nan if (v := est.step(T=None if a != a else a)) is None else v for a, _ in rows])
        assert np.isfinite(ours).sum() > 1000
        np.testing.assert_array_equal(np.isnan(c), np.isnan(ours))
        np.testing.assert_allclose(c[np.isfinite(ours)], ours[np.isfinite(ours)], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(exported[np.isfinite(ours)], ours[np.isfinite(ours)], rtol=1e-9, atol=1e-9)
    st.close()
