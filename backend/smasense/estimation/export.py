"""The model file ``smasense-model/1`` and its C99 and Python exports (DESIGN.md).

All three evaluate the same arithmetic: scale, then ``sum_j w_j prod_i z_i^e_ji`` in the first
regime whose strict bounds hold. Numbers are written with ``repr`` so nothing is lost.
"""

from __future__ import annotations

import re

from .poly import PolyModel

FORMAT = "smasense-model/1"
UNITS = {"T": "degC", "R": "ohm", "theta": "deg", "F_ext": "N", "F_sma": "N", "V": "V", "i": "A"}


def target_unit(target: str) -> str:
    return UNITS.get(target, "")


def model_document(model: PolyModel, *, id: int | None, kind: str, target: str,
                   classifier: dict | None, training: dict, validation: dict) -> dict:
    return {
        "format": FORMAT, "id": id, "kind": kind, "target": target, "inputs": list(model.inputs),
        "degree": model.degree,
        "units": {k: UNITS.get(k, "") for k in [*model.inputs, target]},
        "scaling": {name: {"center": float(c), "scale": float(s)}
                    for name, c, s in zip(model.inputs, model.scaling.center, model.scaling.scale)},
        "regimes": [{"name": r.name, "when": r.when, "exponents": r.exponents.tolist(),
                     "weights": [float(w) for w in r.weights]} for r in model.regimes],
        "classifier": classifier,
        "training": training,
        "validation": validation,
    }


def _ident(name: str) -> str:
    return re.sub(r"\W", "_", name)


def to_python(doc: dict) -> str:
    inputs = doc["inputs"]
    args = ", ".join(f"{_ident(n)}" for n in inputs)
    lines = [
        f'"""smasense model {doc["id"]} ({doc["kind"]}): predicts {doc["target"]} in {target_unit(doc["target"])} from {", ".join(inputs)}.',
        "",
        f"Generated from {doc['format']}; no dependencies. Units: "
        + ", ".join(f"{k} in {v}" for k, v in doc["units"].items()) + '."""',
        "",
        f"INPUTS = {inputs!r}",
        f"SCALING = {[(doc['scaling'].get(n, {'center': 0.0, 'scale': 1.0})['center'], doc['scaling'].get(n, {'center': 0.0, 'scale': 1.0})['scale']) for n in inputs]!r}",
        f"REGIMES = {[(r['when'], r['exponents'], r['weights']) for r in doc['regimes']]!r}",
        f"THRESHOLDS_N = {tuple((doc.get('classifier') or {}).get('thresholds_N') or ())!r}",
        f"LEVELS = {tuple((doc.get('classifier') or {}).get('levels') or ('none', 'contact', 'high'))!r}",
        "",
        "",
        f"def predict(*, {args}):",
        f'    """{doc["target"]} ({target_unit(doc["target"])}) for the inputs in their declared units."""',
        f"    x = [{args}]",
        "    z = [(v - c) / s for v, (c, s) in zip(x, SCALING)]",
        "    for when, exponents, weights in REGIMES:",
        "        if when is not None and not all(",
        "                (\"lt\" not in b or x[INPUTS.index(k)] < b[\"lt\"]) and (\"gt\" not in b or x[INPUTS.index(k)] > b[\"gt\"])",
        "                for k, b in when.items()):",
        "            continue",
        "        total = 0.0",
        "        for e, w in zip(exponents, weights):",
        "            term = w",
        "            for zi, k in zip(z, e):",
        "                term *= zi ** k",
        "            total += term",
        "        return total",
        "    raise ValueError('no regime holds')",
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


def _c_num(x: float) -> str:
    return repr(float(x))


def to_c(doc: dict) -> str:
    inputs = doc["inputs"]
    n = len(inputs)
    guard = f"SMASENSE_MODEL_{doc['id'] or 0}_H"
    out = [
        f"/* smasense model {doc['id']} ({doc['kind']}): {doc['target']} in N from {', '.join(inputs)}.",
        f" * Generated from {doc['format']}. C99, no dependencies beyond <math.h>-free arithmetic.",
        " * x[] in the order of the inputs, in their declared units: "
        + ", ".join(f"{k} [{v}]" for k, v in doc["units"].items() if k in inputs) + ". */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f"#define SMASENSE_N_INPUTS {n}",
        "",
        f"static const double smasense_center[{n}] = {{{', '.join(_c_num(doc['scaling'].get(k, {'center': 0.0})['center']) for k in inputs)}}};",
        f"static const double smasense_scale[{n}] = {{{', '.join(_c_num(doc['scaling'].get(k, {'scale': 1.0})['scale']) for k in inputs)}}};",
        "",
        "static inline double smasense_ipow(double z, int k) { double r = 1.0; while (k-- > 0) r *= z; return r; }",
        "",
    ]
    for j, r in enumerate(doc["regimes"]):
        m = len(r["weights"])
        exps = ", ".join("{" + ", ".join(str(e) for e in row) + "}" for row in r["exponents"])
        out.append(f"static const int smasense_exp_{j}[{m}][{n}] = {{{exps}}};")
        out.append(f"static const double smasense_w_{j}[{m}] = {{{', '.join(_c_num(w) for w in r['weights'])}}};")
    out += ["", "static inline double smasense_eval(const double z[], const int (*e)[SMASENSE_N_INPUTS], const double *w, int m) {",
            "    double total = 0.0;",
            "    for (int j = 0; j < m; j++) {",
            "        double term = w[j];",
            "        for (int i = 0; i < SMASENSE_N_INPUTS; i++) term *= smasense_ipow(z[i], e[j][i]);",
            "        total += term;",
            "    }",
            "    return total;",
            "}",
            "",
            f"/* {doc['target']} (N) for x[] = {{{', '.join(inputs)}}}. */",
            "static inline double smasense_predict(const double x[]) {",
            f"    double z[{n}];",
            f"    for (int i = 0; i < {n}; i++) z[i] = (x[i] - smasense_center[i]) / smasense_scale[i];"]
    for j, r in enumerate(doc["regimes"]):
        conds = []
        for k, b in (r["when"] or {}).items():
            i = inputs.index(k)
            if "lt" in b:
                conds.append(f"x[{i}] < {_c_num(b['lt'])}")
            if "gt" in b:
                conds.append(f"x[{i}] > {_c_num(b['gt'])}")
        call = f"smasense_eval(z, smasense_exp_{j}, smasense_w_{j}, {len(r['weights'])})"
        out.append(f"    if ({' && '.join(conds) or '1'}) return {call};")
    out.append("    return 0.0 / 0.0; /* no regime holds */")
    out.append("}")
    thr = (doc.get("classifier") or {}).get("thresholds_N") or []
    out += ["", f"#define SMASENSE_N_THRESHOLDS {len(thr)}"]
    if thr:
        out.append(f"static const double smasense_thresholds_N[{len(thr)}] = {{{', '.join(_c_num(t) for t in thr)}}};")
    out += ["/* Contact level of an estimate: 0 none, 1 contact, 2 high (-1: no calibrated thresholds). */",
            "static inline int smasense_classify(double f_hat) {",
            "    int level = 0;"]
    if thr:
        out.append("    for (int k = 0; k < SMASENSE_N_THRESHOLDS; k++) if (f_hat > smasense_thresholds_N[k]) level = k + 1;")
    else:
        out.append("    level = -1; (void)f_hat;")
    out += ["    return level;", "}", "", f"#endif /* {guard} */", ""]
    return "\n".join(out)
