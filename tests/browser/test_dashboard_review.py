"""The dashboard in real Chromium: the estimator views and the contact indicator, an imported recording,
replaying a recorded run, and a fold that extrapolates."""

import pytest

from tests.browser.pages import fit_replied, open_dashboard, ready, screenshot, tick
from tests.forkserver import run_cli
from tests.waiting import wait_for

pytestmark = pytest.mark.browser

# a hang guard for each of the review's fetches (a window of a run, an overlay), not a figure of speed: a
# loaded CI machine once took longer than 10 s to draw an overlay the page had asked for
REVIEW_MS = 60000


def test_estimator_views_and_the_contact_indicator_follow_a_push(browser, start_server, recordings):
    srv = start_server(args=["--sim-speed", "10", "--seed", "13"])
    with srv.client() as c:
        ids = [c.post("/api/datasets", files={"file": (p.name, p.read_bytes())}).json()["id"]
               for k, p in recordings.items() if k != "free"]
        nc_run = c.post("/api/datasets", files={"file": ("free.csv", recordings["free"].read_bytes())}).json()["id"]
    page = browser.new_page(viewport={"width": 1400, "height": 1200})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")
    ready(page)
    # a no-contact model g(T, R): its fitted surface over (T, R)
    page.select_option('#fit-form [name="kind"]', label="no_contact")
    tick(page, nc_run)
    page.fill('#fit-form [name="inputs"]', "T, R")
    page.fill('#fit-form [name="degree"]', "2")
    page.select_option('#fit-form [name="shuffle"]', "true")
    page.click("#fit-model")
    page.wait_for_function("document.getElementById('chart-surface').data && "
                           "document.getElementById('chart-surface').data[0].type === 'surface'", timeout=20000)
    page.wait_for_function("document.getElementById('chart-pred').data[1].y.length > 100", timeout=10000)
    # the contact model, calibrated and activated from the model list
    page.select_option('#fit-form [name="kind"]', label="contact_force")
    page.click("#runs-clear")
    tick(page, *ids)
    page.fill('#fit-form [name="inputs"]', "T, R, theta")
    page.fill('#fit-form [name="degree"]', "3")
    page.select_option('#fit-form [name="shuffle"]', "")
    page.click("#fit-model")
    page.wait_for_function("document.querySelectorAll('#models-table tbody tr').length === 2", timeout=30000)
    row = page.locator("#models-table tbody tr").first
    row.locator("button[data-act=threshold]").click()
    page.wait_for_function("document.getElementById('chart-prf').data && "
                           "document.getElementById('chart-prf').data[2].y.length > 50", timeout=20000)
    row = page.locator("#models-table tbody tr").first
    row.locator("button[data-act=activate]").click()
    page.wait_for_function("document.querySelector('#models-table tbody tr.active-model') !== null", timeout=10000)
    # the status line says it in words (issue 47): the model, its family, the thresholds in N; no raw JSON
    page.wait_for_function("document.getElementById('st-estimator').textContent.includes('contact model')",
                           timeout=20000)
    status = page.text_content("#st-estimator")
    assert "{" not in status and "contact above" in status and " N" in status, status
    assert "ticks/s (set" in page.text_content("#st-rig") and "ticks/s (set" in page.text_content("#loop-rate")
    page.click("#ol-run")                                         # on the same ticked runs
    page.wait_for_function("document.getElementById('chart-sweep').data && "
                           "document.getElementById('chart-sweep').data[0].x.length === 15", timeout=30000)
    screenshot(page, "estimators", "#models-section")

    page.fill("#voltage-input", "2.3")
    page.click("#apply-voltage")
    page.wait_for_function("window.smasense.last && window.smasense.last.theta > 25 && window.smasense.last.t > 150",
                           timeout=60000)
    page.wait_for_selector('[data-contact-state="none"]', timeout=10000)
    page.fill("#push-force", "0.2")
    # 3 s of wall time at 10x: long enough to be seen by a page whose stream lags on a loaded machine (8 s,
    # 0.8 s of wall time, once went unseen in a clean-clone run)
    page.fill("#push-duration", "30")
    page.select_option("#push-mode", "pulse")
    page.click("#push")
    page.wait_for_selector('[data-contact-state="contact"], [data-contact-state="high"]', timeout=30000)
    page.wait_for_selector('[data-contact-state="none"]', timeout=30000)

    # proprioception on the page (issue 21): a pose model from the form fills theta_hat beside the camera's
    # theta and the bend sensor's angle on the angle chart
    page.select_option('#fit-form [name="kind"]', label="pose")
    page.click("#runs-clear")
    tick(page, nc_run)
    page.fill('#fit-form [name="target"]', "")
    page.fill('#fit-form [name="inputs"]', "T, R")
    page.fill('#fit-form [name="degree"]', "3")
    page.click("#fit-model")
    page.wait_for_function(
        "[...document.querySelectorAll('#models-table tbody tr')].some((tr) => tr.textContent.includes('pose'))",
        timeout=30000,
    )
    page.locator("#models-table tbody tr", has_text="pose").locator("button[data-act=activate]").click()
    page.wait_for_function("window.smasense.last && window.smasense.last.theta_hat !== null", timeout=15000)
    names = page.evaluate("document.getElementById('chart-theta').data.map((d) => d.name)")
    assert any(n.startswith("theta_hat") for n in names) and any(n.startswith("bend") for n in names), names
    # the reflex armed from its card: its state and limit shown, released again
    page.fill("#reflex-limit", "0.3")
    page.fill("#reflex-confirm", "0.25")
    page.click("#reflex-arm")
    page.wait_for_selector('#reflex-state[data-reflex-state="armed"]', timeout=10000)
    assert "limit 0.3 N for 0.25 s" in page.text_content("#reflex-state")
    with srv.client() as c:
        assert c.get("/api/reflex").json()["armed"]["limb"]["confirm_s"] == 0.25
    assert page.is_hidden("#reflex-retract-row"), "one coil: nothing can pull the limb back"
    assert page.is_hidden("#reflex-limb-row"), "one limb: no limb to choose (a label's display once overrode .hidden)"
    page.click("#reflex-release")
    page.wait_for_selector('#reflex-state[data-reflex-state="off"]', timeout=10000)
    assert not errors, errors


def test_an_imported_recording_shows_with_its_real_units(browser, start_server, ezloophw_files):
    import json

    from ..conftest import ez_mapping

    srv = start_server(args=["--seed", "14"])
    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    with srv.client() as c:
        rid = c.post("/api/datasets", files={"file": (f.name, f.read_bytes())},
                     data={"mapping": json.dumps(ez_mapping("limb0_rev"))}).json()["id"]
    page = browser.new_page(viewport={"width": 1400, "height": 1200})
    page.goto(srv.url + "/")
    page.wait_for_selector(f'tr[data-run-id="{rid}"]', timeout=15000)
    page.click(f'[data-view-run="{rid}"]')
    page.wait_for_function("document.getElementById('chart-run').data && "
                           "document.getElementById('chart-run').data.length >= 3", timeout=10000)
    names = page.evaluate("document.getElementById('chart-run').data.map((d) => d.name)")
    assert "u (duty)" in names and "T (degC)" in names and "theta (deg)" in names
    assert not any(n.startswith("R ") for n in names), "no resistance in these files"
    tick(page, rid)
    page.click("#hy-show")
    page.wait_for_function("document.getElementById('chart-hyst').data && "
                           "document.getElementById('chart-hyst').data[0].x.length > 50", timeout=10000)
    # the families side by side on this recording: theta from T, where the hysteresis is the whole error
    ready(page)
    page.select_option('#fit-form [name="kind"]', label="no_contact")
    page.fill('#fit-form [name="target"]', "theta")
    page.fill('#fit-form [name="inputs"]', "T")
    page.click("#fam-compare")
    fit_replied(page, "document.getElementById('chart-fam-folds').data && "
                "document.getElementById('chart-fam-folds').data.length === 4")
    names = page.evaluate("document.getElementById('chart-fam-pred').data.map((d) => d.name)")
    assert "measured, heating" in names and "measured, cooling" in names
    assert {n.split(" ")[0] for n in names if "out of fold" in n} == {"poly", "history", "gbm", "mlp"}
    assert (
        "best history" in page.text_content("#chart-fam-folds")
        or "best gbm" in page.text_content("#chart-fam-folds")
        or "best mlp" in page.text_content("#chart-fam-folds")
    )
    screenshot(page, "families", "#models-section")
    # a learned family fitted from the form and activated live
    page.select_option('#fit-form [name="family"]', label="gbm")
    page.click("#fit-model")
    fit_replied(page, "[...document.querySelectorAll('#models-table tbody tr')].some((tr) => "
                "tr.textContent.includes('gbm'))")
    page.locator("#models-table tbody tr", has_text="gbm").locator("button[data-act=activate]").click()
    page.wait_for_function("document.querySelector('#models-table tbody tr.active-model') !== null && "
                           "document.querySelector('#models-table tbody tr.active-model').textContent.includes('gbm')",
                           timeout=10000)


def test_a_recorded_run_replays_scrubs_and_overlays_in_the_live_charts(browser, start_server):
    srv = start_server(args=["--sim-speed", "20", "--seed", "25"])
    runs = []
    with srv.client() as c:
        for V, note_at in ((2.4, 4.0), (1.6, 6.0)):
            run = c.post("/api/runs", json={"kind": "manual"}).json()
            c.post("/api/rig/output", json={"voltage": V})
            span = f"/api/runs/{run['id']}/samples?format=json&max_points=2"
            wait_for(
                lambda span=span: (rows := c.get(span).json()["rows"]) and rows[-1]["t"] >= 20,  # on the run's clock
                "20 s of the run",
                timeout_s=30,
                poll_s=0.05,
            )
            c.post(f"/api/runs/{run['id']}/stop")
            start = c.get(span).json()["rows"][0]["t"]
            c.post(f"/api/runs/{run['id']}/annotations", json={"t": start + note_at, "text": "heater on"})
            runs.append((run["id"], start))
    (a, a0), (b, b0) = runs
    page, errors = open_dashboard(browser, srv)
    page.select_option("#window-s", "10")
    assert not page.is_visible("#review-bar"), "live: no replay controls"
    page.click(f'[data-replay-run="{a}"]')
    page.wait_for_selector(f'#review-bar[data-review-run="{a}"]', timeout=REVIEW_MS)
    # the first 10 s of run a, from the server, in the same charts
    page.wait_for_function(
        "window.smasense.review && window.smasense.review.view && "
        "document.getElementById('chart-T').data[0].x.length > 10 && "
        "document.getElementById('chart-T').data[0].x[0] === window.smasense.review.view.t[0]",
        timeout=REVIEW_MS,
    )
    x = page.evaluate("document.getElementById('chart-T').data[0].x")
    assert a0 <= x[0] and x[-1] <= a0 + 10.0 + 1e-9
    assert page.text_content('#review-dl [data-info="kind"]') == "manual"
    assert page.text_content('#review-dl [data-info="rig (provenance)"]').count("sim") >= 1
    # scrub to the end
    page.evaluate("(() => { const s = document.getElementById('review-scrub'); s.value = s.max;"
                  " s.dispatchEvent(new Event('input')); })()")
    page.wait_for_function("(() => { const x = document.getElementById('chart-T').data[0].x;"
                           f" return x.length && x[x.length - 1] > {a0 + 19}; }})()", timeout=REVIEW_MS)
    # replay from the start at 30x: the cursor moves on its own and stops at the end
    page.evaluate("(() => { const s = document.getElementById('review-scrub'); s.value = s.min;"
                  " s.dispatchEvent(new Event('input')); })()")
    page.select_option("#review-speed", "30")
    page.click("#review-play")
    page.wait_for_function(f"window.smasense.review.cursor > {a0 + 15}", timeout=REVIEW_MS)
    page.wait_for_selector('#review-play[data-playing="false"]', timeout=REVIEW_MS)
    # overlay run b aligned at the operator's note: shifted by the notes' times on the two clocks
    page.select_option("#review-align", "note")
    page.select_option("#review-overlay", str(b))
    page.wait_for_function("(() => { const o = document.getElementById('chart-T').data"
                           ".find((t) => t.name === 'T (overlay)'); return o && o.x.length > 10; })()",
                           timeout=REVIEW_MS)
    assert abs(float(page.get_attribute("#review-bar", "data-overlay-offset")) - ((b0 + 6.0) - (a0 + 4.0))) < 1e-6
    screenshot(page, "replay")
    page.click("#review-live")
    page.wait_for_function("window.smasense.review === null", timeout=5000)
    assert not page.is_visible("#review-bar")
    page.wait_for_function("!document.getElementById('chart-T').data"
                           ".some((t) => t.name === 'T (overlay)' && t.x.length)", timeout=REVIEW_MS)
    assert not errors, errors


def test_a_fold_that_extrapolates_is_marked_on_the_page(browser, start_server, tmp_path):
    # a run that starts cold: the first contiguous fold's temperatures lie below what the others trained on

    csv = tmp_path / "cold.csv"
    run_cli(["simulate", "--t-max", "130", "--duration", "240", "--hold-s", "20", "--seed", "3", "--out", str(csv),
             "--quiet"], timeout=120, check=True)
    srv = start_server(args=["--seed", "15"])
    with srv.client() as c:
        rid = c.post("/api/datasets", files={"file": (csv.name, csv.read_bytes())}).json()["id"]
    page, errors = open_dashboard(browser, srv)
    page.wait_for_selector(f'tr[data-run-id="{rid}"]', timeout=15000)
    tick(page, rid)
    page.select_option('#fit-form [name="kind"]', label="no_contact")
    # the target is typed (a limb's column on a rig with several: theta.limb0), with the bare ones suggested
    assert page.eval_on_selector('#fit-form [name="target"]', "e => [...e.list.options].map((o) => o.value)") == \
        ["F_sma", "F_ext", "theta"]
    page.fill('#fit-form [name="target"]', "theta")
    page.fill('#fit-form [name="inputs"]', "T")
    page.click("#fam-compare")
    fit_replied(page, "document.getElementById('fam-extrapolation').dataset.extrapolatingFolds !== undefined")
    note = page.locator("#fam-extrapolation")
    assert note.get_attribute("data-extrapolating-folds") == "1" and note.is_visible()
    assert "fold 1:" in note.text_content() and "MAE without those rows" in note.text_content()
    ticks = page.evaluate("document.getElementById('chart-fam-folds').data[0].x")
    assert ticks[0] == "fold 1 ⚠" and ticks[1] == "fold 2"
    # a fitted model says it in its table row and in the fit's message
    page.select_option('#fit-form [name="family"]', label="poly")
    page.click("#fit-model")
    fit_replied(page, "document.querySelector('#models-table tbody td[data-extrapolates]') !== null")
    cell = page.wait_for_selector("#models-table tbody td[data-extrapolates]", timeout=10000)
    assert cell.get_attribute("data-extrapolates") == "1" and "⚠" in cell.text_content()
    assert "fold 1" in cell.get_attribute("title")
    page.wait_for_function("document.getElementById('fit-msg').textContent.includes('extrapolates')", timeout=10000)
    assert not errors, errors


def test_the_labs_two_limb_recording_replays_in_its_own_layout_on_a_one_coil_server(browser, start_server,
                                                                                     ezloophw_files):
    """Issue 47: an imported ezloophw run (4 actuators, 2 limbs) replayed as empty charts on the default
    one-coil server, with no message. It replays in its own layout, the command chart in PWM duty, and the
    live charts come back after."""
    srv = start_server(args=["--seed", "15"])
    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    with srv.client() as c:
        run = c.post("/api/datasets", files={"file": (f.name, f.read_bytes())})
        assert run.status_code == 201, run.text
        rid = run.json()["id"]
    page = browser.new_page(viewport={"width": 1400, "height": 1200})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")
    page.wait_for_selector(f'[data-replay-run="{rid}"]', timeout=15000)
    page.click(f'[data-replay-run="{rid}"]')
    page.wait_for_selector(f'#review-bar[data-review-run="{rid}"]', timeout=REVIEW_MS)
    page.wait_for_function(
        "(() => { const d = document.getElementById('chart-T').data; return d && d.some((s) => "
        "s.name === 'T.limb0_fwd' && s.y.some((v) => v !== null)); })()", timeout=REVIEW_MS)
    names = page.evaluate("document.getElementById('chart-theta').data.map((d) => d.name)")
    assert "theta.limb0" in names and "theta.limb1" in names, names
    title = page.evaluate("document.getElementById('chart-u').layout.title.text")
    assert "duty" in title, title
    page.click("#review-live")
    page.wait_for_function("document.getElementById('chart-T').data.some((s) => s.name === 'T')", timeout=REVIEW_MS)
    assert "(V)" in page.evaluate("document.getElementById('chart-u').layout.title.text")
    assert not errors, errors
