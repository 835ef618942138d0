"""Estimation core against independent references (scikit-learn, hand counts, gcc)."""

import importlib.util
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smasense.estimation.codegen import to_c, to_python
from smasense.estimation.document import model_document, model_from_document
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.poly import (
    PAPER_COLD,
    FitError,
    features,
    fit_poly,
    monomial_exponents,
)
from smasense.estimation.threshold import (
    ContactClassifier,
    best,
    confusion,
    release_delays_s,
    scores,
    sweep,
)
from smasense.estimation.validation import (
    cross_validate,
    kfold_indices,
    normalised_error,
)


def synthetic(n=3000, seed=0):
    """Inputs in the units and ranges of the rig: T (degC), R (ohm), theta (deg); a smooth target."""
    rng = np.random.default_rng(seed)
    T = rng.uniform(25, 160, n)
    R = 1.65 + 0.2 * rng.random(n)
    theta = rng.uniform(0, 45, n)
    y = 0.002 * T + 3 * (R - 1.7) ** 2 + 1e-5 * theta**3 - 1e-6 * T**2 * theta + rng.normal(0, 0.01, n)
    return np.column_stack([T, R, theta]), y


def test_monomials_match_scikit_learn():
    from sklearn.preprocessing import PolynomialFeatures

    for n, m in ((1, 3), (2, 2), (3, 3), (3, 1)):
        pf = PolynomialFeatures(m).fit(np.zeros((1, n)))
        np.testing.assert_array_equal(monomial_exponents(n, m), pf.powers_)


def test_fit_and_cv_equal_scikit_learn_on_ill_conditioned_data():
    from sklearn.linear_model import LinearRegression
    from sklearn.model_selection import KFold, cross_val_predict
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    X, y = synthetic()
    raw = features(X, monomial_exponents(3, 3))
    assert np.linalg.cond(raw) > 1e9, "raw monomials in degC are ill-conditioned"
    ours = fit_poly(X, y, ["T", "R", "theta"], 3)
    ref = make_pipeline(StandardScaler(), PolynomialFeatures(3), LinearRegression()).fit(X, y)
    np.testing.assert_allclose(ours.predict(X), ref.predict(X), rtol=1e-7, atol=1e-9)
    cv = cross_validate(X, y, lambda a, b: fit_poly(a, b, ["T", "R", "theta"], 3), folds=3)
    ref_pred = cross_val_predict(make_pipeline(StandardScaler(), PolynomialFeatures(3), LinearRegression()),
                                 X, y, cv=KFold(3, shuffle=False))
    np.testing.assert_allclose(cv.predictions, ref_pred, rtol=1e-7, atol=1e-9)
    assert cv.mae_N == pytest.approx(np.mean(np.abs(ref_pred - y)), rel=1e-9)



def test_scaling_reaches_the_optimum_where_raw_monomials_do_not():
    from sklearn.linear_model import LinearRegression
    from sklearn.preprocessing import PolynomialFeatures

    # the hot regime's narrow resistance range (1.66-1.68 ohm) beside T^3 in degC
    rng = np.random.default_rng(1)
    T, R, theta = rng.uniform(25, 160, 3000), 1.66 + 0.02 * rng.random(3000), rng.uniform(0, 45, 3000)
    y = 40 * (R - 1.67) + 0.01 * T + rng.normal(0, 0.005, 3000)
    X = np.column_stack([T, R, theta])
    assert np.linalg.cond(features(X, monomial_exponents(3, 3))) > 1e13
    ours = np.mean((fit_poly(X, y, ["T", "R", "theta"], 3).predict(X) - y) ** 2)
    P = PolynomialFeatures(3).fit_transform(X)
    unscaled = np.mean((LinearRegression().fit(P, y).predict(P) - y) ** 2)
    assert ours == pytest.approx(0.005**2, rel=0.1), "the noise floor: the least-squares optimum"
    assert unscaled > 10 * ours, "scikit-learn without the scaler misses it"


def test_folds_are_contiguous_unless_shuffled():
    folds = kfold_indices(10, 3)
    assert [f.tolist() for f in folds] == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    shuffled = kfold_indices(10, 3, shuffle=True, seed=1)
    assert sorted(np.concatenate(shuffled).tolist()) == list(range(10))
    assert any(np.any(np.diff(f) > 1) for f in shuffled)
    with pytest.raises(FitError):
        kfold_indices(5, 6)
    with pytest.raises(FitError):
        kfold_indices(5, 1)


def test_normalised_error_uses_only_samples_above_the_floor():
    y = np.array([0.0, 0.01, 0.1, 0.2])
    y_hat = np.array([0.5, 0.5, 0.11, 0.1])
    assert normalised_error(y, y_hat, 0.02) == pytest.approx((0.1 + 0.5) / 2)


def test_regimes_switch_on_strict_bounds():
    rng = np.random.default_rng(3)
    T = rng.uniform(40, 160, 4000)
    R = np.where(T < 100, 1.8 + 0.05 * rng.random(4000), 1.66 + 0.03 * rng.random(4000))
    y = np.where((T < 100) & (R > 1.7), 0.01 * T, 5.0 - 0.02 * T)
    X = np.column_stack([T, R])
    m = fit_poly(X, y, ["T", "R"], 1, cold=PAPER_COLD)
    assert [r.name for r in m.regimes] == ["cold", "hot"]
    np.testing.assert_allclose(m.predict(X), y, atol=1e-9)
    # on the boundary (T == 100) the cold bound does not hold
    assert m.predict(np.array([[100.0, 1.8]]))[0] == pytest.approx(5.0 - 2.0)


def test_underdetermined_and_constant_inputs_are_refused():
    X, y = synthetic(15)
    with pytest.raises(FitError, match="underdetermined"):
        fit_poly(X[:10], y[:10], ["T", "R", "theta"], 3)
    Xc = X.copy()
    Xc[:, 2] = 5.0
    with pytest.raises(FitError, match="rank"):
        fit_poly(Xc, y, ["T", "R", "theta"], 2)
    with pytest.raises(FitError, match="finite"):
        fit_poly(np.vstack([X, [[np.nan, 1, 1]]]), np.append(y, 0), ["T", "R", "theta"], 1)


def test_a_fit_its_data_cannot_carry_names_the_request_field_to_change():
    """Typed errors, not message text: more terms than the data can determine is the degree's doing (422 on
    ``degree``), a regime split that leaves a regime too few samples is the regimes' (422 on ``regimes``)."""
    from smasense.errors import ParamError
    from smasense.estimation.training import Dataset, fit_and_validate

    X, y = synthetic(200)
    n = len(y)

    def dataset(X):
        return Dataset(X, y, np.arange(n, dtype=float), np.zeros(n), "h", 0, ["T", "R", "theta"])

    flat = X.copy()
    flat[:, 2] = 5.0                                   # theta does not vary: rank deficient at degree 2
    with pytest.raises(ParamError) as refused:
        fit_and_validate(dataset(flat), 2, cold=None, folds=3, shuffle=False)
    assert refused.value.field == "degree" and "rank" in refused.value.message
    with pytest.raises(ParamError) as refused:          # no sample is this cold
        fit_and_validate(dataset(X), 1, cold={"T": {"lt": 0.0}}, folds=3, shuffle=False)
    assert refused.value.field == "regimes" and "regime split" in refused.value.message


def test_threshold_metrics_equal_a_hand_count():
    F_ext = np.array([0.0, 0.0, 0.05, 0.10, 0.30, 0.0, 0.08, 0.0])
    F_hat = np.array([0.01, 0.06, 0.02, 0.07, 0.20, 0.00, 0.09, 0.04])
    # truth (floor 0.03): [0,0,1,1,1,0,1,0]; predicted at 0.05: [0,1,0,1,1,0,1,0]
    tp, fp, fn, tn = confusion(F_ext > 0.03, F_hat > 0.05)
    assert (tp, fp, fn, tn) == (3, 1, 1, 3)
    pre, rec, f1 = scores(tp, fp, fn)
    assert (pre, rec) == (0.75, 0.75) and f1 == pytest.approx(0.75)
    curve = sweep(F_hat, F_ext, 0.03, np.array([0.0, 0.03, 0.05, 0.1]))
    assert curve["tp"] == [4, 3, 3, 1] and curve["fp"] == [3, 2, 1, 0]
    # at 0.1 only the 0.20 estimate is above: precision 1, recall 1/4
    assert curve["precision"][3] == 1.0 and curve["recall"][3] == 0.25
    assert best(curve, "f1")["threshold_N"] == 0.05
    assert best(curve, "precision")["threshold_N"] == 0.1


def test_classifier_levels_hysteresis_and_fast_release():
    plain = ContactClassifier((0.05, 0.5))
    assert plain.classify_series(np.array([0.0, 0.06, 0.6, 0.3, 0.04])).tolist() == [0, 1, 2, 1, 0]
    sticky = ContactClassifier((0.05, 0.5), hysteresis=0.5)
    assert sticky.classify_series(np.array([0.06, 0.04, 0.02])).tolist() == [1, 1, 0]
    # a slow decay after release: the plain detector waits for the threshold, the fast release does not
    F = np.concatenate([np.full(20, 0.3), 0.3 * np.exp(-np.arange(60) / 15.0)])
    truth = np.concatenate([np.ones(20, bool), np.zeros(60, bool)])
    t = np.arange(80) * 0.05
    slow = release_delays_s(truth, ContactClassifier((0.05, 10.0)).classify_series(F), t)
    fast = release_delays_s(truth, ContactClassifier((0.05, 10.0), release_fraction=0.3).classify_series(F), t)
    assert fast[0] < slow[0]


def _model(seed=0, regimes=True):
    X, y = synthetic(2000, seed)
    m = fit_poly(X, y, ["T", "R", "theta"], 3, cold=PAPER_COLD if regimes else None)
    doc = model_document(m, id=7, kind="contact_force", target="F_ext",
                         classifier={"thresholds_N": [0.04, 0.5], "levels": ["none", "contact", "high"]},
                         training={"run_ids": [1]}, validation={"folds": 3})
    return m, doc, X


def _load_py(text, tmp_path):
    path = tmp_path / "model_export.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("model_export", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_exports_predict_the_same_numbers(tmp_path):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.fail("gcc is needed to check the C export")
    m, doc, X = _model()
    rng = np.random.default_rng(9)
    pts = np.column_stack([rng.uniform(25, 160, 200), rng.uniform(1.6, 1.9, 200), rng.uniform(0, 45, 200)])
    pts = np.vstack([pts, X[:50], [[99.999, 1.75, 10.0], [100.0, 1.75, 10.0], [50.0, 1.7, 3.0]]])
    server = m.predict(pts)
    np.testing.assert_allclose(model_from_document(doc).predict(pts), server, rtol=1e-12, atol=1e-12)
    fast = Evaluator(doc)
    np.testing.assert_allclose([fast(dict(T=a, R=b, theta=c)) for a, b, c in pts], server, rtol=1e-10, atol=1e-12)
    py = _load_py(to_python(doc), tmp_path)
    np.testing.assert_allclose([py.predict(T=a, R=b, theta=c) for a, b, c in pts], server, rtol=1e-10, atol=1e-12)
    assert [py.classify(v) for v in (0.0, 0.05, 0.6)] == [0, 1, 2]
    (tmp_path / "model.h").write_text(to_c(doc))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "model.h"\nint main(void) { double x[3];\n'
        ' while (scanf("%lf %lf %lf", &x[0], &x[1], &x[2]) == 3) printf("%.17g %d\\n", smasense_predict(x), smasense_classify(smasense_predict(x)));\n'  # noqa: E501
        " return 0; }\n"
    )
    exe = tmp_path / "main"
    subprocess.run(
        [gcc, "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c"), "-lm"], check=True
    )
    out = subprocess.run(
        [str(exe)],
        input="\n".join(" ".join(repr(float(v)) for v in p) for p in pts),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    c_pred = np.array([float(line.split()[0]) for line in out if line])
    np.testing.assert_allclose(c_pred, server, rtol=1e-10, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(20, 170), st.floats(1.55, 1.95), st.floats(-5, 60))
def test_python_export_and_document_agree_everywhere(T, R, theta):
    m, doc, _ = _MODEL
    x = np.array([[T, R, theta]])
    assert _PY.predict(T=T, R=R, theta=theta) == pytest.approx(
        model_from_document(doc).predict(x)[0], rel=1e-9, abs=1e-12
    )


_MODEL = _model(seed=4)
_PY = None


@pytest.fixture(autouse=True, scope="module")
def _py_module(tmp_path_factory):
    global _PY
    _PY = _load_py(to_python(_MODEL[1]), tmp_path_factory.mktemp("py"))


def test_a_limbs_contact_model_is_fitted_and_thresholded_on_that_limbs_force(tmp_path):
    """On a rig with several limbs the truth of a contact model is its target's limb (F_ext.limb1),
    for the fit and for the threshold calibration alike (which once read a bare F_ext)."""
    import numpy as np

    from smasense.estimation.registry import Registry
    from smasense.layout import two_limbs
    from smasense.storage import Storage

    st = Storage(f"sqlite:///{tmp_path / 'limbs.db'}")
    rng = np.random.default_rng(1)
    rows = []
    for k in range(6000):
        T, theta = 40.0 + 30.0 * np.sin(k / 400), 10.0 * np.cos(k / 250)
        pushed = (k // 150) % 3 == 0
        rows.append({"t": k * 0.05, "T.limb1_fwd": T, "theta.limb1": theta + (3.0 if pushed else 0.0),
                     "F_ext.limb1": (0.03 if pushed else 0.0) + rng.normal(0, 0.002), "F_ext.limb0": 5.0})
    run = st.import_run("imported", {}, rows, columns=two_limbs().columns())
    reg = Registry(st)
    model = reg.fit(kind="contact_force", run_ids=[run["id"]], inputs=["T.limb1_fwd", "theta.limb1"], degree=2,
                    folds=3, shuffle=True, T_max=None, regimes="none", target="F_ext.limb1")
    assert model["target"] == "F_ext.limb1"
    reg.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.01, high_force_N=None, run_ids=None)
    thresholds = st.get_model(model["id"])["document"]["classifier"]["thresholds_N"]
    # the truth was limb1's pushes (0.03 N), not limb0's constant 5 N: a threshold between 0 and 0.03 N
    assert 0.0 < thresholds[0] < 0.03, thresholds
    st.close()


def test_threshold_calibration_reuses_the_fits_out_of_fold_predictions(tmp_path, monkeypatch):
    """A calibration on the training runs takes the out-of-fold predictions the fit stored (no second
    cross-validation), and gives exactly what cross-validating again gives; the API never shows them."""
    import numpy as np

    from smasense.estimation import registry as registry_module
    from smasense.estimation.registry import OOF_KEY, Registry
    from smasense.storage import Storage

    st = Storage(f"sqlite:///{tmp_path / 'oof.db'}")
    rng = np.random.default_rng(2)
    rows = []
    for k in range(4000):
        T, theta = 40.0 + 30.0 * np.sin(k / 300), 20.0 + 10.0 * np.cos(k / 210)
        pushed = (k // 120) % 3 == 0
        rows.append({"t": k * 0.05, "T": T, "R": 1.8 - 0.004 * T, "theta": theta + (3.0 if pushed else 0.0),
                     "F_ext": (0.05 if pushed else 0.0) + rng.normal(0, 0.003)})
    run = st.import_run("imported", {}, rows)
    reg = Registry(st)
    model = reg.fit(kind="contact_force", run_ids=[run["id"]], inputs=["T", "theta"], degree=2, folds=3,
                    shuffle=False, T_max=None, regimes="none", family="history")
    assert OOF_KEY not in model["extra"] and OOF_KEY in st.get_model(model["id"])["extra"]
    calls = []
    monkeypatch.setattr(registry_module, "cross_validate", lambda *a, **k: calls.append(1) or None)
    reused = reg.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N=None, run_ids=None)
    assert calls == [], "the stored predictions were used"
    monkeypatch.undo()
    st.update_model(model["id"], extra={OOF_KEY: None})          # as a model fitted before they were stored
    again = reg.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N=None, run_ids=None)
    assert reused["classifier"]["thresholds_N"] == again["classifier"]["thresholds_N"]
    assert reused["curve"] == again["curve"]
    assert (
        reused["classifier"]["calibrated_on"]["extrapolation"] == again["classifier"]["calibrated_on"]["extrapolation"]
    )
    st.close()


def test_the_live_indicator_says_when_its_inputs_are_outside_what_the_model_was_trained_on():
    import numpy as np

    from smasense.estimation.document import model_document
    from smasense.estimation.live_estimator import LiveEstimator
    from smasense.estimation.training import family_fit

    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(60, 110, 500), rng.uniform(1.6, 1.9, 500), rng.uniform(5, 25, 500)])
    y = 0.01 * (X[:, 2] - 5)
    names = ["T", "R", "theta"]
    model = family_fit("poly", names, 1, None)(X, y)
    doc = model_document(model, id=1, kind="contact_force", target="F_ext", classifier=None, inputs=names,
                         training={"input_range": {n: [float(X[:, k].min()), float(X[:, k].max())]
                                                   for k, n in enumerate(names)}}, validation={})
    live = LiveEstimator(contact_force=doc)
    inside = {"T": 80.0, "R": 1.7, "theta": 15.0}
    assert live.estimate(dict(inside))["F_hat"] == pytest.approx(0.1, abs=0.01)
    assert live.outside == [] and live.outside_ticks == 0
    cold = live.estimate(inside | {"T": 27.0})           # the limb at rest: colder than any training row
    assert cold["F_hat"] is None, "no guess outside what the model was trained on"
    assert live.outside == ["T"] and live.outside_ticks == 1
    assert live.describe()["outside_training"] == ["T"]
    live.estimate(inside | {"T": 57.0})                  # within a tenth of the range below it: no extrapolation
    assert live.outside == []
    bent = live.estimate(inside | {"theta": 40.0})       # a push bends the limb past the free runs: named, estimated
    assert live.outside == ["theta"] and bent["F_hat"] == pytest.approx(0.35, abs=0.01)
