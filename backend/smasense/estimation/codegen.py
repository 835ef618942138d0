"""Exports of a ``smasense-model/1`` document: one dependency-free Python module, one C99 header.

Both follow the evaluator's contract (``evaluator.py``) and its arithmetic step for step, so they
give the same numbers (tests compare them with gcc on recorded data):

- Python: ``Estimator().step(T=..., R=..., theta=...) -> float | None`` for every family, keeping
  the play operators' state between calls; memoryless families (poly, gbm, mlp) also have
  ``predict(**inputs)``; plus ``classify``.
- C: ``smasense_state_t``, ``smasense_reset(&s)``, ``double smasense_step(&s, x)`` (x[] in the order
  of ``inputs``, NAN when an input is missing or no regime holds), and for memoryless families
  ``double smasense_predict(x)``; plus ``smasense_classify``. Needs <math.h> (NAN, tanh); link -lm.

Numbers are written with ``repr`` so nothing is lost.
"""

from __future__ import annotations

import inspect
import re

from smasense.columns import CONTACT_LEVELS
from smasense.estimation import cores
from smasense.estimation.document import family_of, feature_names, target_unit
from smasense.estimation.evaluator import CORES, play_tables, tables


def _ident(name: str) -> str:
    return re.sub(r"\W", "_", name)


def _c_num(x: float) -> str:
    return repr(float(x))


def _memoryless(doc: dict) -> bool:
    return not doc.get("history")


# --- Python ------------------------------------------------------------------------------------------
# the exported module runs the evaluator's own functions (cores.py), copied in as source text
_PY_ESTIMATOR = '''

class Estimator:
    """Tick by tick, in time order: ``step(**inputs)`` -> the estimate, or None when an input is missing.

    Keeps the play operators' state (history family); a new Estimator (or reset()) starts a run."""

    def __init__(self):
        self.reset()

    def reset(self):
        self._state = []

    def step(self, **values):
        return estimate(values, INPUTS, PLAY, self._state, _core)
'''


def _source(*functions) -> list[str]:
    return [text for f in functions for text in ("", inspect.getsource(f))]


def to_python(doc: dict) -> str:
    fam = family_of(doc)
    inputs, features = doc["inputs"], feature_names(doc)
    args = ", ".join(_ident(n) for n in inputs)
    lines = [
        f'"""smasense model {doc["id"]} ({doc["kind"]}, family {fam}): predicts {doc["target"]} in '
        f'{target_unit(doc["target"])} from {", ".join(inputs)}.',
        "",
        f"Generated from {doc['format']}; no dependencies. Units: "
        + ", ".join(f"{k} in {v}" for k, v in doc["units"].items()) + ".",
        "Missing inputs (None, NaN) give None; see smasense's evaluator contract." + '"""',
        "",
        "import math",
        "",
        f"FAMILY = {fam!r}",
        f"INPUTS = {inputs!r}",
        f"FEATURES = {features!r}",
        f"PLAY = {play_tables(doc)!r}",
        f"TABLES = {tables(doc)!r}",
        *_source(cores.finite, cores.play_step, cores.estimate, CORES[fam]),
        "",
        f"def _core(x):\n    return {CORES[fam].__name__}(x, *TABLES)",
        _PY_ESTIMATOR,
    ]
    if _memoryless(doc):
        lines += [
            "",
            f"def predict(*, {args}):",
            f'    """{doc["target"]} ({target_unit(doc["target"])}) for the inputs in their declared units (None if one is missing)."""',  # noqa: E501
            # the inputs by their column names (a named column, T.fwd, is not an identifier)
            f"    return Estimator().step(**{{{', '.join(f'{n!r}: {_ident(n)}' for n in inputs)}}})",
            "",
        ]
    lines += [
        f"THRESHOLDS_N = {tuple((doc.get('classifier') or {}).get('thresholds_N') or ())!r}",
        f"LEVELS = {tuple((doc.get('classifier') or {}).get('levels') or CONTACT_LEVELS)!r}",
        "",
        "",
        "def classify(f_hat):",
        '    """Contact level of an estimate: 0 none, 1 contact, 2 high (the model\'s thresholds)."""',
        "    if not THRESHOLDS_N:",
        "        raise ValueError('this model has no calibrated thresholds')",
        "    level = 0",
        "    for k, thr in enumerate(THRESHOLDS_N, start=1):",
        "        if f_hat > thr:",
        "            level = k",
        "    return level",
        "",
    ]
    return "\n".join(lines)


# --- C99 ---------------------------------------------------------------------------------------------
def _c_poly(doc: dict, features: list[str]) -> list[str]:
    n = len(features)
    out = [
        f"static const double smasense_center[{n}] = {{{', '.join(_c_num(doc['scaling'].get(k, {'center': 0.0})['center']) for k in features)}}};",  # noqa: E501
        f"static const double smasense_scale[{n}] = {{{', '.join(_c_num(doc['scaling'].get(k, {'scale': 1.0})['scale']) for k in features)}}};",  # noqa: E501
        "",
        "static inline double smasense_ipow(double z, int k) { double r = 1.0; while (k-- > 0) r *= z; return r; }",
        "",
    ]
    for j, r in enumerate(doc["regimes"]):
        m = len(r["weights"])
        exps = ", ".join("{" + ", ".join(str(e) for e in row) + "}" for row in r["exponents"])
        out.append(f"static const int smasense_exp_{j}[{m}][{n}] = {{{exps}}};")
        out.append(f"static const double smasense_w_{j}[{m}] = {{{', '.join(_c_num(w) for w in r['weights'])}}};")
    out += [
        "",
        "static inline double smasense_eval(const double z[], const int (*e)[SMASENSE_N_FEATURES], const double *w, int m) {",  # noqa: E501
        "    double total = 0.0;",
        "    for (int j = 0; j < m; j++) {",
        "        double term = w[j];",
        "        for (int i = 0; i < SMASENSE_N_FEATURES; i++) term *= smasense_ipow(z[i], e[j][i]);",
        "        total += term;",
        "    }",
        "    return total;",
        "}",
        "",
        "static inline double smasense_core(const double x[]) {",
        f"    double z[{n}];",
        f"    for (int i = 0; i < {n}; i++) z[i] = (x[i] - smasense_center[i]) / smasense_scale[i];",
    ]
    for j, r in enumerate(doc["regimes"]):
        conds = []
        for k, b in (r["when"] or {}).items():
            i = features.index(k)
            if "lt" in b:
                conds.append(f"x[{i}] < {_c_num(b['lt'])}")
            if "gt" in b:
                conds.append(f"x[{i}] > {_c_num(b['gt'])}")
        call = f"smasense_eval(z, smasense_exp_{j}, smasense_w_{j}, {len(r['weights'])})"
        out.append(f"    if ({' && '.join(conds) or '1'}) return {call};")
    out += ["    return NAN; /* no regime holds */", "}"]
    return out


def _c_gbm(doc: dict) -> list[str]:
    feat: list[int] = []
    thr: list[float] = []
    left: list[int] = []
    right: list[int] = []
    leaf: list[int] = []
    value: list[float] = []
    roots: list[int] = []
    for t in doc["gbm"]["trees"]:
        off = len(feat)
        roots.append(off)
        feat += t["feature"]
        thr += t["threshold"]
        left += [off + i for i in t["left"]]
        right += [off + i for i in t["right"]]
        leaf += t["leaf"]
        value += t["value"]
    n, nt = len(feat), len(roots)
    ints = lambda xs: ", ".join(str(int(v)) for v in xs)          # noqa: E731
    return [
        f"#define SMASENSE_N_TREES {nt}",
        f"static const int smasense_root[{nt}] = {{{ints(roots)}}};",
        f"static const int smasense_feature[{n}] = {{{ints(feat)}}};",
        f"static const double smasense_threshold[{n}] = {{{', '.join(_c_num(v) for v in thr)}}};",
        f"static const int smasense_left[{n}] = {{{ints(left)}}};",
        f"static const int smasense_right[{n}] = {{{ints(right)}}};",
        f"static const unsigned char smasense_leaf[{n}] = {{{ints(leaf)}}};",
        f"static const double smasense_value[{n}] = {{{', '.join(_c_num(v) for v in value)}}};",
        "",
        "static inline double smasense_core(const double x[]) {",
        f"    double total = {_c_num(doc['gbm']['baseline'])};",
        "    for (int t = 0; t < SMASENSE_N_TREES; t++) {",
        "        int n = smasense_root[t];",
        "        while (!smasense_leaf[n]) n = x[smasense_feature[n]] <= smasense_threshold[n] ? smasense_left[n] : smasense_right[n];",  # noqa: E501
        "        total += smasense_value[n];",
        "    }",
        "    return total;",
        "}",
    ]


def _c_mlp(doc: dict) -> list[str]:
    m = doc["mlp"]
    out = [
        f"static const double smasense_center[{len(m['center'])}] = {{{', '.join(_c_num(v) for v in m['center'])}}};",
        f"static const double smasense_scale[{len(m['scale'])}] = {{{', '.join(_c_num(v) for v in m['scale'])}}};",
    ]
    sizes = []
    for k, layer in enumerate(m["layers"]):
        n_in, n_out = len(layer["W"]), len(layer["b"])
        sizes.append((n_in, n_out))
        rows = ", ".join("{" + ", ".join(_c_num(v) for v in row) + "}" for row in layer["W"])
        out.append(f"static const double smasense_W{k}[{n_in}][{n_out}] = {{{rows}}};")
        out.append(f"static const double smasense_b{k}[{n_out}] = {{{', '.join(_c_num(v) for v in layer['b'])}}};")
    width = max(max(a, b) for a, b in sizes)
    out += ["", "static inline double smasense_core(const double x[]) {",
            f"    double a[{width}], o[{width}];",
            f"    for (int i = 0; i < {sizes[0][0]}; i++) a[i] = (x[i] - smasense_center[i]) / smasense_scale[i];"]
    for k, (n_in, n_out) in enumerate(sizes):
        last = k == len(sizes) - 1
        out += [
            f"    for (int j = 0; j < {n_out}; j++) o[j] = smasense_b{k}[j];",
            f"    for (int i = 0; i < {n_in}; i++) for (int j = 0; j < {n_out}; j++) o[j] += a[i] * smasense_W{k}[i][j];",  # noqa: E501
            f"    for (int j = 0; j < {n_out}; j++) a[j] = {'o[j]' if last else 'tanh(o[j])'};",
        ]
    out += [f"    return {_c_num(m['y_center'])} + {_c_num(m['y_scale'])} * a[0];", "}"]
    return out


def to_c(doc: dict) -> str:
    fam = family_of(doc)
    inputs, features = doc["inputs"], feature_names(doc)
    hist = doc.get("history")
    guard = f"SMASENSE_MODEL_{doc['id'] or 0}_H"
    n_radii = len(hist["radii"]) if hist else 1
    out = [
        f"/* smasense model {doc['id']} ({doc['kind']}, family {fam}): {doc['target']} in {target_unit(doc['target'])} "
        f"from {', '.join(inputs)}.",
        f" * Generated from {doc['format']}. C99; needs <math.h> (link with -lm).",
        " * x[] in the order of the inputs, in their declared units: "
        + ", ".join(f"{k} [{v}]" for k, v in doc["units"].items() if k in inputs) + ".",
        " * A missing input is NAN; the result is then NAN (also when no regime holds). */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <math.h>",
        "",
        f"#define SMASENSE_N_INPUTS {len(inputs)}",
        f"#define SMASENSE_N_FEATURES {len(features)}",
        "",
        "/* The play operators' state; memoryless families carry an unused one. */",
        f"typedef struct {{ int started; double p[{n_radii}]; }} smasense_state_t;",
        "static inline void smasense_reset(smasense_state_t *s) { s->started = 0; }",
        "static inline int smasense_finite(double v) { return v == v && v - v == 0.0; }",
        "",
    ]
    if fam in ("poly", "history"):
        out += _c_poly(doc, features)
    elif fam == "gbm":
        out += _c_gbm(doc)
    elif fam == "mlp":
        out += _c_mlp(doc)
    out += ["", f"/* {doc['target']} for x[] = {{{', '.join(inputs)}}}, one call per tick in time order. */",
            "static inline double smasense_step(smasense_state_t *s, const double x[]) {",
            "    double f[SMASENSE_N_FEATURES];"]
    if hist:
        d = inputs.index(hist["driver"])
        radii = ", ".join(_c_num(r) for r in hist["radii"])
        out += [f"    static const double radii[{n_radii}] = {{{radii}}};",
                f"    double d = x[{d}];",
                "    if (!smasense_finite(d)) return NAN;",
                f"    if (!s->started) {{ for (int j = 0; j < {n_radii}; j++) s->p[j] = d; s->started = 1; }}",
                f"    for (int j = 0; j < {n_radii}; j++) {{",
                "        double lo = d - radii[j], hi = d + radii[j];",
                "        double p = s->p[j] > lo ? s->p[j] : lo;",
                "        p = p < hi ? p : hi;",
                "        s->p[j] = p;",
                f"        f[{len(inputs)} + j] = (d - p) / radii[j];",
                "    }"]
    else:
        out.append("    (void)s;")
    out += ["    for (int i = 0; i < SMASENSE_N_INPUTS; i++) { if (!smasense_finite(x[i])) return NAN; f[i] = x[i]; }",
            "    return smasense_core(f);", "}"]
    if not hist:
        out += ["", "static inline double smasense_predict(const double x[]) {",
                "    smasense_state_t s; smasense_reset(&s);", "    return smasense_step(&s, x);", "}"]
    thr = (doc.get("classifier") or {}).get("thresholds_N") or []
    out += ["", f"#define SMASENSE_N_THRESHOLDS {len(thr)}"]
    if thr:
        out.append(f"static const double smasense_thresholds_N[{len(thr)}] = {{{', '.join(_c_num(t) for t in thr)}}};")
    out += ["/* Contact level of an estimate: 0 none, 1 contact, 2 high (-1: no calibrated thresholds). */",
            "static inline int smasense_classify(double f_hat) {",
            "    int level = 0;"]
    if thr:
        out.append(
            "    for (int k = 0; k < SMASENSE_N_THRESHOLDS; k++) if (f_hat > smasense_thresholds_N[k]) level = k + 1;"
        )
    else:
        out.append("    level = -1; (void)f_hat;")
    out += ["    return level;", "}", "", f"#endif /* {guard} */", ""]
    return "\n".join(out)
