"""Would a joint check of the contact model's inputs withhold the reflex's false firings? On the databases that
``bench/contact_at_rest.py`` leaves (one per seed), the distance of each babbling tick's (T, R, theta) to the
contact model's training rows, standardised by the training rows' spread, against what the training runs
themselves show.

    .venv/bin/python bench/contact_ood.py /tmp/contact-at-rest-*/db.sqlite

Per database: the training rows' leave-one-run-out distance (each row to the nearest row of the other training
runs: how far a run the model never saw lies, tick by tick) at its 50th, 99th and 99.9th percentiles and
maximum; the leave-one-row-out distance's 99.9th percentile (its neighbours are the same run's next ticks, so it
is small); and, in the last babbling run, the share of ticks, of contact ticks and of firing onsets (the first
tick of each run of ticks with F_hat over 0.05 N while the indicator says contact) beyond each threshold,
with the onsets' own distances. Then each onset's state (T, R, theta, the command u: at the floor once the reflex
has cut) and its 20 nearest training rows: the share of them in contact (F_ext over the 0.02-N floor). A share
of 0 is a state the training saw only free (the model misfits it); a share of 1 is one the training saw only in
contact (no model of T, R and theta alone can tell them apart).
"""

from __future__ import annotations

import argparse

import numpy as np

from smasense.storage.db import Storage

LIMIT_N = 0.05
CONTACT_FLOOR_N = 0.02
INPUTS = ("T", "R", "theta")


def rows(st: Storage, run_id: int) -> dict[str, np.ndarray]:
    a = st.sample_arrays(run_id)
    X = np.column_stack([a[c] for c in INPUTS])
    ok = np.isfinite(X).all(1)
    return {"X": X[ok], **{c: a[c][ok] for c in ("F_hat", "contact", "F_ext", "u", "t")}}


def distances(db: str) -> dict:
    from sklearn.neighbors import NearestNeighbors

    st = Storage(f"sqlite:///{db}")
    try:
        doc = next(m for m in reversed(st.list_models()) if m["kind"] == "contact_force")
        doc = st.get_model(doc["id"])["document"]
        train = [int(r) for r in doc["training"]["run_ids"]]
        loaded = {r: rows(st, r) for r in train}
        parts = {r: p["X"] for r, p in loaded.items()}
        F_train = np.concatenate([p["F_ext"] for p in loaded.values()])
        babbling = [r["id"] for r in st.list_runs() if r["kind"] == "babbling" and r["id"] not in train]
        b = rows(st, max(babbling))
    finally:
        st.close()
    X = np.vstack(list(parts.values()))
    mu, sd = X.mean(0), X.std(0)
    lro = np.concatenate([
        NearestNeighbors(n_neighbors=1).fit((np.vstack([q for k, q in parts.items() if k != r]) - mu) / sd)
        .kneighbors((p - mu) / sd)[0][:, 0] for r, p in parts.items()])
    nn = NearestNeighbors(n_neighbors=2).fit((X - mu) / sd)
    loo = nn.kneighbors((X - mu) / sd)[0][:, 1]
    d = nn.kneighbors((b["X"] - mu) / sd, n_neighbors=1)[0][:, 0]
    fire = (b["F_hat"] > LIMIT_N) & (b["contact"] > 0)
    onsets = np.flatnonzero(fire & ~np.r_[False, fire[:-1]])
    contact = b["contact"] > 0
    near = nn.kneighbors((b["X"][onsets] - mu) / sd, n_neighbors=20, return_distance=False)
    out = {"lro": np.percentile(lro, [50, 99, 99.9, 100]), "loo_999": float(np.percentile(loo, 99.9)),
           "onset_d": d[onsets], "onset_F": b["F_hat"][onsets], "rows": [],
           "onsets": [(float(b["t"][k]), *map(float, b["X"][k]), float(b["u"][k]), float(b["F_hat"][k]),
                       float(np.mean(F_train[idx] > CONTACT_FLOOR_N))) for k, idx in zip(onsets, near)]}
    for name, thr in (("row-out p99.9", out["loo_999"]), ("run-out p99", out["lro"][1]),
                      ("run-out max", out["lro"][3])):
        out["rows"].append((name, thr, 100 * float(np.mean(d > thr)), int((d[contact] > thr).sum()), int(contact.sum()),
                            int((d[onsets] > thr).sum()), len(onsets)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("databases", nargs="+")
    args = ap.parse_args()
    found = []
    print("| database | leave-run-out distance p50 / p99 / p99.9 / max | onsets: F_hat / distance | threshold | "
          "babbling ticks beyond | contact ticks beyond | onsets beyond |")
    print("|---|---|---|---|---|---|---|")
    for db in args.databases:
        r = distances(db)
        if not len(r["onset_d"]):
            continue
        found.append((db, r))
        lro = " / ".join(f"{x:.2f}" for x in r["lro"])
        onsets = ", ".join(f"{f:.3f} N / {x:.2f}" for f, x in zip(r["onset_F"], r["onset_d"]))
        for name, thr, share, c_beyond, n_c, o_beyond, n_o in r["rows"]:
            print(f"| {db.split('/')[-2]} | {lro} | {onsets} | {name} {thr:.3f} | {share:.1f} % | "
                  f"{c_beyond} of {n_c} | {o_beyond} of {n_o} |")
    print("\n| database | onset t (s) | T (degC) | R (ohm) | theta (deg) | u (V) | F_hat (N) | "
          "its 20 nearest training rows in contact |")
    print("|---|---|---|---|---|---|---|---|")
    for db, r in found:
        for t, T, R, theta, u, F, share in r["onsets"]:
            print(f"| {db.split('/')[-2]} | {t:.1f} | {T:.1f} | {R:.4f} | {theta:.1f} | {u:.2f} | {F:.3f} | "
                  f"{100 * share:.0f} % |")


if __name__ == "__main__":
    main()
