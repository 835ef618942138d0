"""The paper's claims, each checked against the simulator's numbers with a stated rule.

``smasense reproduce`` gathers the numbers (a slow free heating/cooling cycle, the 16-run plate
campaign, the T_max sweep, Tables I and II) and calls the functions here; each returns a
:class:`Finding` with the claim, the paper's value, the simulator's value, the rule and the verdict.
Nothing here knows the paper's numbers except to print them beside ours: the rules are about the
shape of the physics (an ordering, a ratio, a knee), not about matching a value.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field

import numpy as np

from smasense.beam import f_sma_from_theta_deg
from smasense.estimation.hysteresis import branches

PAPER_EXPERIMENT = "the paper's experiment"


@dataclass
class Finding:
    claim: str
    paper: str
    simulated: dict
    rule: str
    reproduced: bool
    note: str = ""
    scenario: str = PAPER_EXPERIMENT      # what it was judged on; the paper's own experiment is listed first
    # the one number the rule turns on, and the rule's bound for it (None: the rule has several parts);
    # over many benches (reproduce --seeds N) its median and 5-95 % range are stated
    figure: str = ""
    value: float | None = None
    bound: float | None = None
    # how far it holds across the sourced range of a constant that decides it (reproduce's sensitivity stage):
    # per constant, per value's label, whether the rule held and the figure there; the default's label included
    across: dict[str, dict[str, dict]] = field(default_factory=dict)
    # False: the data the rule needs were not given (reproduce --quick has no real recordings): "not judged",
    # never "not reproduced"
    judged: bool = True

    @property
    def verdict(self) -> str:
        return "not judged" if not self.judged else "reproduced" if self.reproduced else "not reproduced"

    def public(self) -> dict:
        return asdict(self) | {"verdict": self.verdict}

    def across_text(self) -> str:
        """``constant: value held/missed, ...`` for each constant swept."""
        return "; ".join(f"{name}: " + ", ".join(f"{label} {'held' if v['reproduced'] else 'missed'}"
                                                 for label, v in values.items())
                         for name, values in self.across.items())


@dataclass
class Cycle:
    """A slow free heating/cooling cycle as the controller sees it (sensor columns, aligned)."""

    t: np.ndarray
    T: np.ndarray
    R: np.ndarray
    F_sma: np.ndarray
    heating: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.heating = self.t <= self.t[np.nanargmax(self.T)]

    @classmethod
    def from_columns(cls, columns: dict[str, np.ndarray], smooth_s: float = 1.0) -> "Cycle":
        """From sample columns (``t``, ``T``, ``R``, ``theta``, NaN where missing): T and R are
        averaged over ``smooth_s``, theta takes the median (it drops outlier frames)."""
        t = columns["t"]
        n = max(1, int(round(smooth_s / np.median(np.diff(t)))))
        theta = _moving(columns["theta"], n, np.nanmedian)
        return cls(t, _moving(columns["T"], n, np.nanmean), _moving(columns["R"], n, np.nanmean),
                   f_sma_from_theta_deg(np.nan_to_num(theta)))


def _num(x) -> float | None:
    """A figure as a plain float, None for NaN or nothing."""
    return None if x is None or not np.isfinite(x) else float(x)


def _moving(x: np.ndarray, n: int, stat) -> np.ndarray:
    """Causal moving statistic over ``n`` samples (NaN-aware)."""
    padded = np.concatenate([np.full(n - 1, x[0]), x])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)        # all-NaN windows (sensor gaps) give NaN
        return stat(np.lib.stride_tricks.sliding_window_view(padded, n), axis=1)


def loop_area(x: np.ndarray, y: np.ndarray) -> float:
    """Area of the closed path (x, y) after scaling both to [0, 1] (shoelace formula)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    x = (x - x.min()) / np.ptp(x)
    y = (y - y.min()) / np.ptp(y)
    return float(0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))


def resistance_knee_C(c: Cycle, fraction: float = 0.95) -> float:
    """Thermocouple reading on heating at which ``fraction`` of the drop of R is complete."""
    R, T = c.R[c.heating], c.T[c.heating]
    k_peak = int(np.nanargmax(R))
    drop = R[k_peak] - np.nanmin(R[k_peak:])
    return float(T[k_peak + np.flatnonzero(R[k_peak:] < R[k_peak] - fraction * drop)[0]])


def _at(c: Cycle, col: np.ndarray, T0: float, width: float = 1.0) -> float:
    m = c.heating & (np.abs(c.T - T0) < width)
    return float(np.nanmean(col[m])) if m.any() else float("nan")


def deconfliction(c: Cycle, knee_C: float) -> Finding:
    cold = c.T < knee_C
    ratio = loop_area(c.T[cold], c.F_sma[cold]) / loop_area(c.R[cold], c.F_sma[cold])
    return Finding(
        claim="resistance de-conflicts the temperature hysteresis below the knee",
        paper="R-F is nearly single-valued while T-F shows a wide heating/cooling loop below about 90 degC",
        simulated={"loop_area_ratio_T_over_R": round(ratio, 2), "below_C": round(knee_C, 1)},
        rule="normalised loop area of T-F_sma at least 3x that of R-F_sma, thermocouple below the knee",
        reproduced=bool(ratio >= 3.0), scenario="a slow free heating/cooling cycle (20 min triangle)",
        figure="loop area T-F / R-F", value=_num(ratio), bound=3.0)


def branch_gap_N(x: np.ndarray, F: np.ndarray, branch: np.ndarray, bins: int = 10, min_n: int = 20) -> float | None:
    """The median over quantile bins of ``x`` of |median F heating - median F cooling|: how far apart
    the two branches lie at equal ``x`` (None when no bin holds both branches)."""
    ok = np.isfinite(x) & np.isfinite(F) & (branch != 0)
    if ok.sum() < 2 * min_n:
        return None
    edges = np.unique(np.quantile(x[ok], np.linspace(0.0, 1.0, bins + 1)))
    gaps = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = ok & (x >= lo) & (x <= hi)
        h, c = F[m & (branch > 0)], F[m & (branch < 0)]
        if len(h) >= min_n and len(c) >= min_n:
            gaps.append(abs(float(np.median(h)) - float(np.median(c))))
    return float(np.median(gaps)) if gaps else None


def babbling_deconfliction(runs: list[dict[str, np.ndarray]], knee_C: float) -> Finding:
    """The paper's own experiment: free motor babbling (no contact). Below the knee, the heating and
    cooling branches of F_sma at equal R against at equal T (branches by a 1-s smoothed dT/dt)."""
    per_run = []
    for a in runs:
        branch = branches(a["t"], a["T"], window_s=1.0)
        below = a["T"] < knee_C
        gap_T = branch_gap_N(a["T"][below], a["F_sma"][below], branch[below])
        gap_R = branch_gap_N(a["R"][below], a["F_sma"][below], branch[below])
        per_run.append((gap_T, gap_R))
    usable = [(t, r) for t, r in per_run if t is not None and r is not None]
    ok = bool(usable) and all(r <= 0.5 * t for t, r in usable)
    worst = max((r / t for t, r in usable if t > 0), default=None)
    return Finding(
        claim="on the paper's no-contact babbling, resistance de-conflicts the hysteresis below the knee",
        paper="R-F is nearly single-valued while T-F shows a wide heating/cooling loop below about 90 degC",
        simulated={"gap_at_equal_T_N": [None if t is None else round(t, 4) for t, _ in per_run],
                   "gap_at_equal_R_N": [None if r is None else round(r, 4) for _, r in per_run],
                   "below_C": round(knee_C, 1), "runs": len(runs)},
        rule="in every babbling run, the median heating/cooling gap of F_sma over ten quantile bins at equal R "
             "is at most half the gap at equal T (thermocouple below the knee; branches by the sign of a 1-s "
             "smoothed dT/dt)",
        reproduced=ok, figure="worst run's gap at equal R / at equal T", value=_num(worst), bound=0.5,
        note="" if ok else "judged on the paper's experiment (babbling, T_max 135 degC, setpoints 10-40 deg); the "
             "slow free cycle below shows the de-confliction, this experiment does not: the simulator's cooling line "
             "with no critical stress is the lead")


def no_contact_model(mae_N: dict[str, float | None]) -> Finding:
    """``mae_N``: contiguous 3-fold CV error of m = 2 fits, '{T,R} split' and '{T}'."""
    tr, t = mae_N.get("T,R split"), mae_N.get("T")
    ok = tr is not None and t is not None and tr <= 0.8 * t
    return Finding(
        claim="the no-contact model {T,R} with the cold/hot split is clearly better than {T} alone",
        paper="MAE 0.118 N (normalised 15.28 %) with {T,R} and the split, 'significantly improved' over T alone",
        simulated={"mae_N": {k: None if v is None else round(v, 4) for k, v in mae_N.items()}},
        rule="contiguous 3-fold CV, degree m = 2, the same rows: MAE{T,R, split} <= 0.8 MAE{T}",
        reproduced=bool(ok), figure="MAE{T,R split} / MAE{T}",
        value=_num(tr / t) if tr is not None and t else None, bound=0.8)


def saturation(c: Cycle, knee_C: float) -> Finding:
    band = _at(c, c.R, knee_C - 10) - _at(c, c.R, knee_C)
    above = abs(_at(c, c.R, knee_C + 20) - _at(c, c.R, knee_C))
    dF = _at(c, c.F_sma, knee_C + 20) - _at(c, c.F_sma, knee_C)
    return Finding(
        claim="R saturates above the knee while the force still rises",
        paper="resistance saturates around the 90 degC transition; temperature keeps informing the force",
        simulated={
            "knee_C": round(knee_C, 1),
            "R_drop_in_band_ohm": round(band, 4),
            "R_change_knee_to_knee_plus_20_ohm": round(above, 4),
            "F_sma_rise_N": round(dF, 3),
        },
        rule="over the 20 degC above the knee R changes by < 10 % of its drop through the band, "
        "while F_sma rises by > 0.5 N",
        reproduced=bool(above < 0.1 * band and dF > 0.5),
        scenario="a slow free heating/cooling cycle (20 min triangle)",
        figure="R change above the knee / drop through the band", value=_num(above / band) if band else None,
    )


def campaign_contact(rows: list[dict], min_minutes: float = 2.0) -> list[Finding]:
    """``rows``: per run ``plate_mm``, ``T_max``, ``contact_min`` (F_ext > 10 mN), ``duration_min``."""
    def cell(p, t):
        return next((r for r in rows if r["plate_mm"] == p and r["T_max"] == t), None)

    hot = {f"{r['plate_mm']:g} mm @ {r['T_max']:g} C": round(r["contact_min"], 1) for r in rows if r["T_max"] >= 100}
    cool = {f"{p:g} mm @ 85 C": round(cell(p, 85.0)["contact_min"], 1) for p in (20.0, 30.0) if cell(p, 85.0)}
    return [
        Finding(claim="the campaign reaches every plate at T_max 100-130 degC",
                paper="contact at every plate distance 20-50 mm (the contact dataset)",
                simulated={"contact_minutes": hot}, rule=f"each run has >= {min_minutes:g} min of F_ext > 10 mN",
                reproduced=bool(hot) and all(v >= min_minutes for v in hot.values()),
                figure="least contact of a run (min)", value=min(hot.values(), default=None), bound=min_minutes),
        Finding(claim="the 20 and 30 mm plates are reached at T_max 85 degC",
                paper="contact at the near plates even at the lowest T_max",
                simulated={"contact_minutes": cool}, rule=f"each run has >= {min_minutes:g} min of F_ext > 10 mN",
                reproduced=bool(cool) and all(v >= min_minutes for v in cool.values()),
                figure="least contact of a run (min)", value=min(cool.values(), default=None), bound=min_minutes,
                note="at T_max 85 degC the wire sits near 92 degC, 30 % into its transformation; the coil then "
                     "makes about 0.5 N, less than the 0.79-1.19 N the near plates need (docs/physics.md 9.1). "
                     "The defaults (A_s/A_f 88/98 degC, C = 10.3 MPa/degC) are left as sourced."),
    ]


def operating_limit(sweep: dict, knee_C: float) -> Finding:
    rows = [r for r in sweep["sweep"] if r.get("ratio_R_over_T") is not None]
    below = [r["ratio_R_over_T"] for r in rows if r["T_max"] <= knee_C - 3]
    above = [r["ratio_R_over_T"] for r in rows if r["T_max"] >= knee_C + 10]
    limit = sweep["limit_T_max"]
    ok = (bool(below) and all(0.8 <= x <= 1.25 for x in below) and bool(above) and all(x >= 1.5 for x in above)
          and limit is not None and abs(limit - knee_C) <= 10.0)
    return Finding(
        claim="an operating limit emerges near the resistance knee",
        paper="{R,theta} and {T,theta} err alike up to T_max = 90 degC, then {R,theta} errs more",
        simulated={"limit_T_max_C": limit, "knee_C": round(knee_C, 1),
                   "ratio_range_below": [round(min(below), 3), round(max(below), 3)] if below else None,
                   "ratio_min_above": round(min(above), 3) if above else None},
        rule="ratio MAE{R,theta}/MAE{T,theta} in [0.8, 1.25] for T_max <= knee - 3 degC, >= 1.5 for T_max >= "
             f"knee + 10 degC, and the sweep's limit ({sweep['rule']}) within 10 degC of the knee",
        reproduced=bool(ok), figure="limit - knee (degC)", value=None if limit is None else _num(limit - knee_C))


TABLE1_NOTE = ("The paper's Table I prints {T,theta} 0.0620 N against {R,theta} 0.0250 N, the opposite order. Its "
               "text, the Fig. 5 caption, Fig. 6 and Table II all say resistance adds little and does worse than "
               "temperature above the limit, so the Table I headers look swapped (docs/physics.md 9, phenomenon 16). "
               "The simulator's ordering follows the text.")


def signal_ordering(mae: dict[str, float]) -> Finding:
    rtt, rt, tt = mae["R,T,theta"], mae["R,theta"], mae["T,theta"]
    return Finding(
        claim="Table I ordering: {R,T,theta} about as good as {T,theta}; {R,theta} clearly worse",
        paper="text: R adds little over T; Table I as printed: {R,T,theta} 0.0247, {R,theta} 0.0250, {T,theta} 0.0620 N",  # noqa: E501
        simulated={"mae_N": {k: round(v, 5) for k, v in mae.items()}, "R_theta_over_T_theta": round(rt / tt, 2)},
        rule="MAE{R,T,theta} <= 1.25 MAE{T,theta} and MAE{R,theta} >= 1.25 MAE{T,theta} (contiguous 3-fold CV)",
        reproduced=bool(rtt <= 1.25 * tt and rt >= 1.25 * tt),
        note=TABLE1_NOTE, figure="MAE{R,theta} / MAE{T,theta}", value=_num(rt / tt), bound=1.25,
    )


def recall_gap(rows: list[dict], T_max: float) -> Finding:
    """``rows``: signals, F_thresh_N, precision, recall, n_contact at the paper's thresholds."""
    by = {(r["signals"], r["F_thresh_N"]): r for r in rows}
    thresholds = sorted({r["F_thresh_N"] for r in rows})
    checks = []
    for thr in thresholds:
        t, r = by.get(("T,theta", thr)), by.get(("R,theta", thr))
        if t and r and t["n_contact"] > 0:
            checks.append(t["recall"] > r["recall"] and abs(t["precision"] - r["precision"]) <= 15.0
                          and t["precision"] > 0)
        else:
            checks.append(False)
    gaps = [by[("T,theta", thr)]["recall"] - by[("R,theta", thr)]["recall"] for thr in thresholds
            if ("T,theta", thr) in by and ("R,theta", thr) in by]
    return Finding(
        claim="Table II: below the limit {T,theta} recalls more contacts than {R,theta} at similar precision",
        paper="at T_max 90 degC, 0.04 N: recall 60.7 vs 42.9 %; 0.08 N: 54.9 vs 31.4 %; precision within 3 points",
        simulated={"T_max_C": T_max, "rows": rows},
        rule="at each of the paper's thresholds (ground truth F_ext > F_thresh, out-of-fold predictions): "
             "recall{T,theta} > recall{R,theta}, |precision difference| <= 15 points, precision > 0",
        reproduced=bool(checks) and all(checks),
        figure="least recall{T,theta} - recall{R,theta} (points)", value=_num(min(gaps)) if gaps else None, bound=0.0,
        note="the simulated plate forces are small (about 0.07 x the coil's excess force, 2w/J, docs/physics.md 3): "
             "below 90 degC few samples reach the paper's thresholds")


def memory_helps(results: list[dict]) -> Finding:
    """The paper's open question: is the inconclusive result the estimator's or the physics'?

    ``results``: :func:`smasense.estimation.analyses.compare_families` outputs, each with its ``data`` label."""
    def mae(r, family):
        return next((f["mae"] for f in r["families"] if f["family"] == family and "mae" in f), None)

    real = [r for r in results if r["data"].startswith("real")]
    memory = ("history", "gbm", "mlp")
    gains = {r["data"]: round(mae(r, "poly") / min(m for f in memory if (m := mae(r, f)) is not None), 2) for r in real}
    campaign = {",".join(r["inputs"]): {f: mae(r, f) for f in ("poly", *memory)} for r in results
                if r["data"] == "simulated campaign" and r["target"] == "F_ext"}
    resistance = None
    if "T,theta" in campaign and "R,T,theta" in campaign:
        best_T = min(v for v in campaign["T,theta"].values() if v is not None)
        best_RT = min(v for v in campaign["R,T,theta"].values() if v is not None)
        resistance = {"best_T_theta_N": round(best_T, 5), "best_R_T_theta_N": round(best_RT, 5),
                      "R_helps": bool(best_RT < 0.9 * best_T)}
    return Finding(
        claim="Estimators that see the past (play-operator features) answer the paper's open question: the "
              "memoryless estimator, not the physics, is what fails on the hysteresis",
        paper="open: 'It is uncertain if this inconclusive result arises from our simplistic choice of estimator, "
              "or from the underlying physics.'",
        simulated={"real_theta_from_T_gain_over_poly": gains, "campaign_F_ext_mae_N": campaign,
                   "resistance_once_memory_is_there": resistance},
        rule="on every real recording, the best memory family's contiguous-CV MAE of theta from T is at most half "
             "the polynomial's",
        reproduced=bool(gains) and all(g >= 2.0 for g in gains.values()), judged=bool(gains),
        figure="least gain over poly on a recording", value=min(gains.values(), default=None), bound=2.0,
        note="an answer rather than a reproduction: the paper did not try estimators with memory; "
             "the real recordings have no resistance, so whether R helps once memory is there is judged on the "
             "simulated campaign only" if gains else "the real recordings were not available")


PAIR_SCENARIO = "the paper's limb with both coils (sim:pair)"


def opposite_coil(best: dict[str, dict[str, float]]) -> Finding:
    """Does the opposite coil's T and R help the pose and contact estimates?

    ``best``: per dataset, the best family's contiguous-CV MAE with the driven coil's signals alone
    (``"own"``) and with the opposite coil's added (``"both"``)."""
    ratio = {k: round(v["both"] / v["own"], 3) for k, v in best.items() if v.get("own") and v.get("both") is not None}
    one_coil = [k for k in ratio if not k.startswith("signed")]
    signed = [k for k in ratio if k.startswith("signed")]
    holds = bool(ratio) and all(ratio[k] >= 0.9 for k in one_coil) and all(ratio[k] <= 0.7 for k in signed)
    return Finding(
        claim="On the paper's limb with both coils, the opposite coil's T and R add nothing to the pose or contact "
              "estimate while only one coil drives the limb, and are needed once both do",
        paper="not studied: the paper's limb 'contains a set of SMA wire coils along each edge' and its experiments "
              "used one; its future work names 'the use of multiple SMA muscles simultaneously'",
        simulated={"best_mae_own_and_both": best, "both_over_own": ratio},
        rule="the best family's contiguous 3-fold MAE with the opposite coil's T and R is at least 0.9 x without them "
             "on the one-coil experiments (the paper's babbling, the plate campaign) and at most 0.7 x on signed "
             "babbling that drives both coils",
        reproduced=holds, figure="most both/own on signed babbling",
        value=max((ratio[k] for k in signed), default=None), bound=0.7,
        note="an answer from the simulator, not a reproduction: the opposite coil's R changes there only with its own "
             "temperature and a tiny axial stress (the resistivity of detwinned martensite, rho_detwinned_rel, is 0: "
             "no source gives a number), so it cannot report the stretch the driven coil gives it",
        scenario=PAIR_SCENARIO)


PROPRIO_SCENARIO = "the paper's future work on the simulated limb (its setpoints, T_max 115 degC)"


def proprioceptive_tracking(summaries: dict[str, dict], minutes: float) -> Finding:
    """Control on the estimate: the PI fed by theta_hat tracks within 1.5x of the camera-fed run's error."""
    err = {k: v["tracking_error_deg"] for k, v in summaries.items()}
    cam, est = err.get("camera"), err.get("estimate")
    ratio = None if not cam or est is None else est / cam
    drift = (summaries.get("estimate", {}).get("drift") or {}).get("change_deg")
    return Finding(
        claim="A babbling PI fed by the pose model's estimate from T and R alone tracks the camera's angle within 1.5x "
              "of the camera-fed run's error",
        paper="future work: 'true proprioception' needs the camera gone from the loop; the paper's detector still "
              "reads theta from the camera",
        simulated={"tracking_error_deg": err, "estimate_over_camera": ratio, "estimate_drift_deg": drift,
                   "minutes": minutes},
        rule="tracking error against the camera (settled half of each hold) with theta_source estimate <= 1.5 x with "
             "theta_source camera, on the same setpoints and seed",
        reproduced=ratio is not None and ratio <= 1.5,
        figure="error on the estimate / on the camera", value=_num(ratio), bound=1.5,
        note="smasense's own aim, not a claim of the paper; the bend sensor's row is in the tracking table",
        scenario=PROPRIO_SCENARIO)


def true_proprioception(scores: dict[str, dict]) -> Finding:
    """Contact detection with theta_hat in place of the camera's theta keeps most of its F1."""
    f1 = {k: v["f1"] for k, v in scores.items()}
    ratio = None if not f1.get("camera") else f1["estimate"] / f1["camera"]
    return Finding(
        claim="Contact is detected with no camera in the loop: with theta_hat in place of theta the F1 at the "
        "calibrated threshold stays within 10 % of the camera's",
        paper="future work: true proprioception (the paper's detector reads T, R and the camera's theta)",
        simulated={"f1": f1, "estimate_over_camera": ratio, "scores": scores},
        rule="F1 (contact when F_ext > 0.02 N, contiguous 3-fold, F1-optimal threshold) with theta_hat >= 0.9 x with theta",  # noqa: E501
        reproduced=ratio is not None and ratio >= 0.9,
        figure="F1 on theta_hat / on theta", value=_num(ratio), bound=0.9,
        note="the same 16-run campaign and folds for every angle source; theta_hat was recorded live as the server "
        "would (the pose model ran in every campaign run)",
        scenario=PROPRIO_SCENARIO,
    )


def contact_reflex(results: dict[str, dict], limit_N: float) -> Finding:
    """The reflex lowers the peak force and the time above the limit in each scenario."""
    lower = {
        name: r["with"]["peak_N"] < r["without"]["peak_N"]
        and r["with"]["above_limit_s"] <= r["without"]["above_limit_s"]
        for name, r in results.items()
    }
    return Finding(
        claim="The contact reflex limits the force: with it, the peak force and the time above the limit are lower "
              "than without it in the same scenario",
        paper="future work: 'detect contact forces and limit them' to protect a person",
        simulated={"limit_N": limit_N, "peak_N": {n: {k: r[k]["peak_N"] for k in r} for n, r in results.items()},
                   "above_limit_s": {n: {k: r[k]["above_limit_s"] for k in r} for n, r in results.items()},
                   "rise_after_cut_N": {n: r["with"].get("rise_after_cut_N") for n, r in results.items()}},
        rule="peak F_ext with the reflex < without, and time above the limit with <= without, in every scenario",
        reproduced=bool(lower) and all(lower.values()),
        figure="most peak with / without the reflex", bound=1.0,
        value=max((v for r in results.values()
                   if r["without"]["peak_N"] and (v := _num(r["with"]["peak_N"] / r["without"]["peak_N"])) is not None),
                  default=None),
        note="cutting the heating stops the coil pulling harder, but the force it holds falls only as the wire cools "
             "back through its transformation (its hysteresis holds the martensite fraction): the wire's cooling, "
             "not the thermocouple's lag, limits how fast the force falls; a rise after the cut is the estimate's "
             "delay and the wire's heat still flowing in",
        scenario=PROPRIO_SCENARIO)


def contact_anywhere(results: dict[str, dict]) -> Finding:
    f1 = {k: {"tip": v["tip"]["f1"], "mid": v["mid"]["f1"]} for k, v in results.items()}
    cam = f1.get("camera", {})
    ratio = None if not cam.get("tip") else cam["mid"] / cam["tip"]
    return Finding(
        claim="A contact detector trained on tip contact generalises to contact at mid-limb (F1 within 20 % of its "
              "tip F1)",
        paper="future work: contact at more than one location (its contacts were at one location only)",
        simulated={"f1": f1, "mid_over_tip": ratio},
        rule="F1 on mid-limb plate runs at the tip-calibrated threshold >= 0.8 x the tip's out-of-fold F1",
        reproduced=ratio is not None and ratio >= 0.8,
        figure="F1 mid-limb / tip", value=_num(ratio), bound=0.8,
        note="a contact at mid-limb has the moment F s (half the tip's for the same force): the coil's excess the "
             "model reads maps to twice the force there, so a tip-trained model underestimates mid-limb forces",
        scenario=PROPRIO_SCENARIO)
