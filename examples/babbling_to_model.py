# %% [markdown]
# # From a babbling run to a contact model you can evaluate anywhere
#
# A notebook kept as a plain-text script (the "percent" format: Jupyter with jupytext, VS Code and
# PyCharm open it as cells). Run it against a server on the simulated rig, e.g.
#
#     smasense serve --sim-speed 20 &          # 20x real time: the whole walk in about a minute
#     python examples/babbling_to_model.py [URL]
#
# It walks the paper's pipeline: a thermal calibration, the thermal model and its supervisor,
# motor babbling against a plate, a contact-force model with its cross-validation, the threshold,
# and the model downloaded and evaluated with pandas, with no server. The suite runs it
# (tests/integration/test_client.py) against the app in the same process.

# %%
import sys
import tempfile
from pathlib import Path

from smasense.client import Client, load_model


def main(
    lab: Client, *, babbling_s: float = 600.0, calibration_hold_s: float = 45.0, out_dir: Path | None = None
) -> dict:
    # %% [markdown]
    # ## 1. Thermal calibration: open-loop voltage steps, then the affine model T[k+1] = a1 T[k] + a2 u[k] + a3

    # %%
    calibration = lab.start("thermal_calibration", hold_s=calibration_hold_s).wait()
    thermal = lab.fit_thermal([calibration.id])
    print(f"thermal model {thermal['id']}: a1={thermal['a1']:.5f} a2={thermal['a2']:.4f} a3={thermal['a3']:.4f} "
          f"(one-step RMSE {thermal['rmse_C']:.2f} degC)")
    lab.activate_supervisor(thermal["id"], T_max=110.0)

    # %% [markdown]
    # ## 2. Motor babbling against a plate 20 mm from the tip, under the supervisor

    # %%
    run = lab.start(
        "babbling", T_max=110.0, duration_s=babbling_s, hold_s=min(30.0, babbling_s / 8), plate_mm=20.0
    ).wait()
    df = run.samples()
    print(run, f"- {len(df)} rows, in contact {float((df['F_ext'] > 0.02).mean()):.0%} of the time")

    # %% [markdown]
    # ## 3. A contact-force model on {T, R, theta}, cross-validated in contiguous folds, and its threshold

    # %%
    model = lab.fit_model("contact_force", [run.id], inputs=["T", "R", "theta"], degree=2)
    print(f"model {model['id']}: out-of-fold MAE {model['validation']['mae_N']:.4f} N")
    threshold = lab.calibrate_threshold(model["id"], objective="f1")["classifier"]
    print(f"threshold {threshold['thresholds_N'][0]:.3f} N, out-of-fold F1 {threshold['f1_optimal']['f1']:.3f}")

    # %% [markdown]
    # ## 4. Download it and evaluate it on the run with pandas alone

    # %%
    path = lab.download_model(model["id"], (out_dir or Path(tempfile.mkdtemp())) / f"contact_model_{model['id']}.json")
    estimator = load_model(path)
    df["F_hat_offline"] = estimator.predict(df)
    df["contact_offline"] = estimator.classify(df)
    error = (df["F_hat_offline"] - df["F_ext"]).abs().mean()
    print(f"{estimator}: MAE on the babbling run (in sample) {error:.4f} N")
    return {"calibration": calibration, "thermal": thermal, "run": run, "model": model, "threshold": threshold,
            "path": path, "samples": df}


# %%
if __name__ == "__main__":
    with Client(sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8000") as lab:
        main(lab)
