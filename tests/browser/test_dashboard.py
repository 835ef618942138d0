"""The dashboard in real Chromium (Debian's, driven by Python playwright)."""

import pytest

from tests.waiting import wait_for

pytestmark = pytest.mark.browser


def ready(page) -> None:
    """The page is streaming and its forms are built from the OpenAPI document."""
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.wait_for_selector('body[data-forms="ready"]', timeout=15000)


def open_dashboard(browser, srv, **page_kw):
    """A page on the server's dashboard, ready, with its page errors collected."""
    page = browser.new_page(**({"viewport": {"width": 1400, "height": 1000}} | page_kw))
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")
    ready(page)
    return page, errors


def tick(page, *run_ids) -> None:
    """Tick runs in the runs table (the way fits, sweeps and the hysteresis view take them)."""
    for rid in run_ids:
        page.check(f'[data-pick-run="{rid}"]', timeout=15000)
    page.wait_for_function(f"document.getElementById('runs-picked').dataset.picked === '{','.join(map(str, run_ids))}'",
                           timeout=5000)


def fit_replied(page, condition: str, timeout_ms: float = 10000) -> None:
    """Wait for a fit or comparison the page asked for: first for the server's reply (the page's message
    stops saying "…" once it has it), however long the work takes (pytest's timeout bounds it), then for
    ``condition``, which the reply draws within ``timeout_ms``."""
    page.wait_for_function("!document.getElementById('fit-msg').textContent.endsWith('…')", timeout=0)
    page.wait_for_function(condition, timeout=timeout_ms)


def screenshot(page, name: str, selector: str | None = None) -> None:
    """The README's screenshots come from these tests: ``make screenshots`` points this at docs/screenshots."""
    import os
    from pathlib import Path

    out = Path(os.environ.get("SMASENSE_SCREENSHOTS_DIR", "tests/.artifacts/screenshots"))
    out.mkdir(parents=True, exist_ok=True)
    if selector:
        page.locator(selector).screenshot(path=str(out / f"{name}.png"))
    else:
        page.screenshot(path=str(out / f"{name}.png"), full_page=False)


def last_T(page) -> float:
    return page.evaluate("() => { const y = document.getElementById('chart-T').data[0].y;"
                         " for (let i = y.length - 1; i >= 0; i--) if (y[i] !== null) return y[i]; return null; }")


def test_live_charts_voltage_control_and_reconnect(browser, start_server):
    srv = start_server(args=["--sim-speed", "10", "--seed", "7"])
    page = browser.new_page()
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")

    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    # each chart is redrawn in its own task, so each is waited for (not one, then the others read at once)
    page.wait_for_function("['chart-R', 'chart-T', 'chart-theta', 'chart-F', 'chart-u']"
                           ".every((id) => document.getElementById(id).data[0].x.length > 20)", timeout=15000)
    assert page.get_attribute("[data-contact-state]", "data-contact-state") == "unknown"

    T0 = last_T(page)
    page.fill("#voltage-input", "2.3")
    page.click("#apply-voltage")
    page.wait_for_function(f"(() => {{ const y = document.getElementById('chart-T').data[0].y;"
                           f" return y[y.length - 1] > {T0 + 15}; }})()", timeout=30000)
    assert last_T(page) > T0 + 15

    srv.stop()
    page.wait_for_selector('[data-connection-state="disconnected"]', timeout=15000)
    # while the server is away the page backs off: 0.5, 1, 2 s (not a retry storm, not NaN)
    page.wait_for_function("window.smasense.reconnects.length >= 4", timeout=20000)
    assert page.evaluate("window.smasense.reconnects.slice(0, 4)") == [500, 1000, 2000, 3000]
    srv.start()
    page.wait_for_selector('[data-connection-state="connected"]', timeout=20000)
    assert page.evaluate("window.smasense.reconnects") == [], "a connection resets the backoff"
    page.wait_for_function("document.getElementById('chart-T').data[0].x.length > 5", timeout=15000)

    assert all(u.startswith(srv.url) or u.startswith("ws://127.0.0.1") for u in requests), \
        f"the page loaded something from elsewhere: {[u for u in requests if not u.startswith(srv.url)]}"
    assert not errors, errors


def test_run_start_stop_and_csv_download_from_the_page(browser, start_server):
    srv = start_server(args=["--sim-speed", "5", "--seed", "8"])
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.click("#start-run")
    page.wait_for_function("!document.getElementById('stop-run').disabled", timeout=10000)
    # the start says what it did to the output, where it happens
    page.wait_for_function("document.getElementById('run-msg').textContent.includes('current floor')", timeout=10000)
    assert "set the voltage now" in page.text_content("#output-msg")
    with srv.client() as c:                  # some samples recorded before the stop
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) > 20, "the run to record", 20)
    page.click("#stop-run")
    row = page.wait_for_selector("#runs-table tbody tr[data-run-id]", timeout=10000)
    run_id = row.get_attribute("data-run-id")
    page.wait_for_function(f"document.querySelector('tr[data-run-id=\"{run_id}\"]').textContent.includes('stopped')",
                           timeout=10000)
    with page.expect_download() as dl:
        page.click(f'tr[data-run-id="{run_id}"] a:text("CSV")')
    text = open(dl.value.path()).read()
    assert text.splitlines()[0].startswith("t,u_nom,u,V,i,R,T,theta")
    assert len(text.splitlines()) > 20


def test_calibrate_fit_and_babble_from_the_page(browser, start_server):
    srv = start_server(args=["--sim-speed", "100", "--seed", "9"])
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")
    ready(page)

    page.select_option("#run-kind", "thermal_calibration")
    page.fill('[name="params.hold_s"]', "15")
    page.click("#start-run")
    page.wait_for_function("!document.getElementById('run-progress').classList.contains('hidden')", timeout=10000)
    row = page.wait_for_selector("#runs-table tbody tr[data-run-id]", timeout=10000)
    run_id = row.get_attribute("data-run-id")
    page.wait_for_function(f"document.querySelector('tr[data-run-id=\"{run_id}\"]').textContent.includes('completed')",
                           timeout=30000)
    tick(page, run_id)
    page.click("#tm-fit")
    page.wait_for_function("document.getElementById('chart-thermal').data && "
                           "document.getElementById('chart-thermal').data[1].y.length > 100", timeout=15000)
    assert page.locator("#tm-table tbody tr").count() == 1

    page.select_option("#run-kind", "babbling")
    page.wait_for_selector('[name="params.n_setpoints"]')
    page.fill('[name="params.T_max"]', "100")
    page.fill('[name="params.hold_s"]', "600")                  # long enough to stop it
    page.fill('[name="params.n_setpoints"]', "3")
    page.click("#start-run")
    page.wait_for_function("document.getElementById('run-progress').value > 20", timeout=20000)
    assert "setpoint" in page.text_content("#run-progress-text")
    page.wait_for_function(
        "(() => { const y = document.getElementById('chart-theta').data.find((d) => d.name === 'setpoint').y;"
        " return y.length > 0 && y[y.length - 1] !== null; })()",
        timeout=10000,
    )
    page.click("#stop-run")
    try:
        page.wait_for_function(
            "document.getElementById('run-progress-text').textContent.includes('stopped')", timeout=15000
        )
    except Exception as exc:  # what the page and the server said, for the failure's report
        with srv.client() as c:
            seen = {
                "run-msg": page.text_content("#run-msg"),
                "progress": page.text_content("#run-progress-text"),
                "page": page.evaluate(
                    "[window.smasense.runId, window.smasense.progressRun, [...window.smasense.endedRuns]]"
                ),
                "server run": c.get("/api/rig").json()["run"],
                "runs": [(r["id"], r["kind"], r["status"]) for r in c.get("/api/runs").json()],
                "errors": errors,
            }
        raise AssertionError(f"the stopped run was not shown stopped: {seen}") from exc
    assert not errors, errors


def test_a_run_that_ends_unseen_by_the_stream_is_shown_ended(browser, start_server):
    """The stream drops a slow page's oldest messages, events included, and misses what happens while it
    reconnects: a run whose end the page never heard of is settled from its record."""
    srv = start_server(args=["--sim-speed", "20", "--seed", "4"])
    page, errors = open_dashboard(browser, srv)
    page.select_option("#run-kind", "thermal_calibration")
    page.fill('[name="params.hold_s"]', "30")
    page.click("#start-run")
    page.wait_for_function("document.getElementById('run-progress-text').textContent.includes('step')", timeout=20000)
    page.evaluate("window.smasense.ws.onmessage = () => {}")       # deaf from here: no run_ended will arrive
    with srv.client() as c:
        run_id = c.get("/api/rig").json()["run"]["id"]
        assert c.post(f"/api/runs/{run_id}/stop").status_code == 200
    page.wait_for_function(
        f"document.getElementById('run-progress-text').textContent === 'run {run_id} stopped: stopped by user'",
        timeout=20000,
    )
    assert page.is_hidden("#run-progress") and errors == []


def test_simulator_controls_set_the_plate_and_push_the_limb(browser, start_server):
    srv = start_server(args=["--sim-speed", "10", "--seed", "11"])
    with srv.client() as c:
        c.post("/api/rig/output", json={"voltage": 2.4})
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.fill("#plate-input", "25")
    page.fill("#ambient-input", "22")
    # a refresh of the rig's state meanwhile leaves what was typed (it used to put the server's "no plate" back)
    page.evaluate("async () => (await import('/static/js/panels/rig.js')).refreshRig()")
    assert page.input_value("#plate-input") == "25" and page.input_value("#ambient-input") == "22"
    page.click("#set-plate")
    page.wait_for_function("document.getElementById('sim-msg').textContent.includes('plate at 25')", timeout=5000)
    with srv.client() as c:
        sim = c.get("/api/rig").json()["sim"]
    assert sim["plates"]["limb"]["plate_mm"] == 25.0 and sim["T_amb_C"] == 22.0
    # heating against the plate: the force plate reads the contact on the chart
    page.wait_for_function("(() => { const y = document.getElementById('chart-F').data[1].y;"
                           " return y.slice(-20).some((v) => v !== null && v > 0.03); })()", timeout=60000)
    page.fill("#plate-input", "")
    page.click("#set-plate")
    page.select_option("#push-mode", "pulse")
    page.fill("#push-force", "0.3")
    page.fill("#push-duration", "2")
    t_push = page.evaluate("window.smasense.last.t")
    page.click("#push")
    page.wait_for_function("document.getElementById('sim-msg').textContent.includes('push 0.3 N')", timeout=5000)
    # the push on the chart: any drawn point after it was sent (the page draws within its drawing budget,
    # so the last few buckets need not hold it at 10x, where the 2-s pulse lasts 0.2 s of wall time)
    page.wait_for_function(f"(() => {{ const d = document.getElementById('chart-F').data[1];"
                           f" return d.x.some((x, i) => x >= {t_push} && d.y[i] !== null && d.y[i] > 0.1); }})()",
                           timeout=15000)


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
    page.fill("#push-duration", "8")          # 0.8 s of wall time at 10x: the indicator's state must be seen
    page.select_option("#push-mode", "pulse")
    page.click("#push")
    page.wait_for_selector('[data-contact-state="contact"], [data-contact-state="high"]', timeout=10000)
    page.wait_for_selector('[data-contact-state="none"]', timeout=15000)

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
    page.click("#reflex-arm")
    page.wait_for_selector('#reflex-state[data-reflex-state="armed"]', timeout=10000)
    assert "limit 0.3 N" in page.text_content("#reflex-state")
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


def test_the_live_window_stays_bounded_however_long_it_runs(browser, start_server):
    # at 50x, ten wall seconds are over eight simulated minutes of 50 Hz rows, far more than a window's pixels
    srv = start_server(args=["--sim-speed", "50", "--seed", "15"])
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.wait_for_function("window.smasense.last && window.smasense.last.t > 120", timeout=60000)
    t1 = page.evaluate("window.smasense.t[window.smasense.t.length - 1]")
    page.wait_for_function(f"window.smasense.last.t > {t1 + 60}", timeout=30000)
    n, t2, drawn, width = page.evaluate("[window.smasense.t.length, window.smasense.t[window.smasense.t.length - 1],"
                                        " document.getElementById('chart-T').data[0].x.length,"
                                        " Math.max(...['chart-R', 'chart-T', 'chart-theta', 'chart-F', 'chart-u']"
                                        ".map((id) => document.getElementById(id).clientWidth - 60))]")
    assert n <= width + 4, f"the page holds no more points than it has pixels: {n} for {width} px"
    assert t2 > t1 + 60, "and still follows the stream"
    assert 0 < drawn <= width + 4, "each redraw plots at most one point a pixel per trace"


def test_server_text_is_escaped_and_the_supervisor_is_shown(browser, start_server, tmp_path):
    from smasense.storage import Storage

    markup = '<img src=x onerror="window.__pwned = 1">'
    st = Storage(f"sqlite:///{tmp_path / 'smasense.db'}")
    run = st.create_run("manual", {}, {"kind": "sim"})
    st.finish_run(run["id"], "aborted", markup)  # e.g. an instrument's error text
    tm = st.add_thermal_model(
        a1=0.9984, a2=0.0956, a3=-0.024, dt_s=0.05, rmse_C=0.18, n_pairs=8000, run_ids=[run["id"]]
    )
    st.close()
    srv = start_server(args=["--sim-speed", "10", "--seed", "9"])
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(srv.url + "/")
    page.wait_for_selector(f'#runs-table tr[data-run-id="{run["id"]}"]', timeout=15000)
    cells = page.locator(f'#runs-table tr[data-run-id="{run["id"]}"] td').all_text_contents()
    assert markup in cells, "the reason is shown as text"
    assert page.evaluate("window.__pwned") is None and page.locator("#runs-table img").count() == 0

    assert page.get_attribute("#supervisor", "data-supervisor-state") == "off"
    with srv.client() as c:
        assert c.post(f"/api/thermal-models/{tm['id']}/activate", json={"T_max": 40, "gamma": 0.8}).status_code == 200
        c.post("/api/rig/output", json={"voltage": 2.6})
    page.wait_for_selector('#supervisor[data-supervisor-state="limiting"]', timeout=30000)
    text = page.text_content("#supervisor")
    assert f"thermal model {tm['id']}" in text and "T_max 40" in text and "LIMITING" in text
    assert not errors, errors


def test_a_long_window_stays_within_its_point_budget_and_keeps_the_peak(browser, start_server):
    srv = start_server(args=["--sim-speed", "50", "--seed", "21"])
    with srv.client() as c:
        c.post("/api/rig/output", json={"voltage": 2.6})              # a heating peak, then cooling
        wait_for(lambda: ((c.get("/api/rig").json()["last_sample"] or {}).get("T") or 0) >= 120, "a heating peak",
                 timeout_s=30, poll_s=0.05)
        c.post("/api/rig/output", json={"voltage": 0.0})
        peak = max(r["T"] for r in c.get("/api/stream/history?max_points=100000").json()["rows"] if r["T"] is not None)
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.select_option("#window-s", "3600")
    page.wait_for_function(
        "document.getElementById('window-note').textContent.includes('from the server')", timeout=15000
    )
    # the charts redrawn with the window's past from the server (not only the page's own few seconds of rows)
    page.wait_for_function("window.smasense.seeded && window.smasense.seeded.rows > 10 &&"
                           " document.getElementById('chart-T').data[0].x[0] === window.smasense.t[0]", timeout=15000)
    n, held, width, top = page.evaluate(
        "[document.getElementById('chart-T').data[0].x.length, window.smasense.t.length,"
        " Math.max(...['chart-R', 'chart-T', 'chart-theta', 'chart-F', 'chart-u']"
        ".map((id) => document.getElementById(id).clientWidth - 60)),"
        " Math.max(...document.getElementById('chart-T').data[0].y.filter((v) => v !== null))]"
    )
    assert n <= width + 4 and held <= width + 4, (n, held, width)
    assert top >= peak - 1e-9, "the peak survives decimation"
    screenshot(page, "live-hour-window")


def test_a_note_is_added_found_after_a_reload_and_in_the_csv(browser, start_server):
    srv = start_server(args=["--sim-speed", "10", "--seed", "22"])
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    page.wait_for_selector('#ann-table tr[data-kind="run_start"]', timeout=15000)
    page.fill("#ann-text", "wire touched the clamp")
    page.click("#ann-add")
    page.wait_for_selector('#ann-table tr[data-kind="note"]', timeout=10000)
    page.reload()
    page.wait_for_selector('#ann-table tr[data-kind="note"]', timeout=15000)
    assert "wire touched the clamp" in page.text_content("#ann-table")
    with srv.client() as c:
        assert "wire touched the clamp" in c.get(f"/api/runs/{run['id']}/annotations?format=csv").text


def test_two_pages_stream_at_once_and_a_page_without_the_token_is_read_only(browser, start_server):
    srv = start_server(args=["--sim-speed", "10", "--seed", "23"], env={"SMASENSE_API_TOKEN": "s3cret"})
    pages = [browser.new_page(), browser.new_page()]
    for page in pages:
        page.goto(srv.url + "/")
    for page in pages:
        page.wait_for_selector('[data-connection-state="connected"]', timeout=15000)
        page.wait_for_function("document.getElementById('chart-T').data[0].x.length > 20", timeout=15000)
        page.wait_for_function("document.body.classList.contains('read-only')", timeout=10000)
        assert not page.is_visible("#estop") and not page.is_visible("#apply-voltage") and page.is_visible("#unlock")
    pages[1].evaluate("localStorage.setItem('smasense-token', 's3cret')")
    pages[1].reload()
    pages[1].wait_for_selector('[data-connection-state="connected"]', timeout=15000)
    pages[1].wait_for_function(
        "!document.body.classList.contains('read-only') && window.smasense.rig !== null", timeout=10000
    )
    assert pages[1].is_visible("#estop")


# buttons that read or only change the page itself: everything else sends a write, and a page without the
# token must not show it (issue 35: the models table's activate and calibrate buttons were shown)
READ_ONLY_BUTTONS = {"view", "Play", "Back to live", "Pause", "Resume", "Untick all", "Unlock controls",
                     "Hysteresis branches of the first ticked run (with the picked model)"}


def test_a_page_without_the_token_shows_no_button_that_writes(browser, start_server):
    token = {"Authorization": "Bearer s3cret"}
    srv = start_server(args=["--sim-speed", "10", "--seed", "25"], env={"SMASENSE_API_TOKEN": "s3cret"})
    T, rows = 25.0, ""
    for k in range(600):                       # a wire that heats with u: a thermal model fits it
        u = 0.1 * (k // 30 % 20)
        rows += f"{0.05 * k:.2f},{T:.3f},{(k % 30) * 0.5},{1.8 + 0.003 * (k % 13)},{0.01 * (k % 7)},{u:.2f}\n"
        T = 0.98 * T + 2.0 * u + 0.5
    with srv.client() as c:
        run = c.post("/api/datasets", headers=token,
                     files={"file": ("p.csv", "t,T,theta,R,F_ext,u\n" + rows, "text/csv")})
        assert run.status_code == 201, run.text
        m = c.post("/api/models", headers=token, json={"kind": "contact_force", "run_ids": [run.json()["id"]],
                                                       "inputs": ["T", "R", "theta"], "degree": 1, "folds": 2})
        assert m.status_code == 201, m.text
        tm = c.post("/api/thermal-models", headers=token, json={"run_ids": [run.json()["id"]], "input": "V"})
        assert tm.status_code == 201, tm.text
    page = browser.new_page()
    page.goto(srv.url + "/")
    page.wait_for_function("document.body.classList.contains('read-only')", timeout=10000)
    page.wait_for_selector("#models-table tbody tr", timeout=15000)
    page.wait_for_selector("[data-show-tm]", timeout=15000)
    visible = page.evaluate("""() => [...document.querySelectorAll('button:not(.modebar-btn), a[data-supervise-tm]')]
        .filter((b) => b.offsetParent !== null).map((b) => b.textContent.trim() || b.outerHTML.slice(0, 120))""")
    assert set(visible) <= READ_ONLY_BUTTONS, set(visible) - READ_ONLY_BUTTONS
    assert "view" in visible, "the models table is shown, read-only"




def test_forms_come_from_the_schemas_and_errors_land_on_their_fields(browser, start_server):
    srv = start_server(args=["--sim-speed", "10", "--seed", "24"])
    with srv.client() as c:
        rid = c.post("/api/runs", json={"kind": "manual"}).json()["id"]
        c.post(f"/api/runs/{rid}/stop")
    page, errors = open_dashboard(browser, srv)
    page.select_option("#run-kind", "babbling")
    field = page.locator('#run-form label[data-path="params.hold_s"]')
    field.wait_for()
    # label with unit, the default as placeholder, the limits: all from BabblingParams' JSON schema
    assert "hold_s (s)" in field.text_content() and "> 0.5" in field.text_content()
    assert page.get_attribute('[name="params.hold_s"]', "placeholder") == "60"
    assert page.get_attribute('[name="params.hold_s"]', "max") == "3600"
    # a ParamError from the experiment's own checks ...
    page.fill('[name="params.T_max"]', "300")
    page.click("#start-run")
    page.wait_for_selector('#run-form label.has-error[data-path="params.T_max"]', timeout=10000)
    assert "hard trip" in page.text_content('#run-form [data-field-error="params.T_max"]')
    # ... and one from FastAPI's validation of the body (loc ["body", "degree"]) land on their fields
    tick(page, rid)
    page.fill('#ol-form [name="degree"]', "9")
    page.click("#ol-run")
    page.wait_for_selector('#ol-form label.has-error[data-path="degree"]', timeout=10000)
    assert "less than or equal to 6" in page.text_content('#ol-form [data-field-error="degree"]')
    page.select_option("#run-kind", "manual")
    page.fill('[name="params.plate_mm"]', "500")
    page.click("#start-run")
    page.wait_for_selector('#run-form label.has-error[data-path="params.plate_mm"]', timeout=10000)
    # a list that cannot be read is caught before anything is sent
    page.fill('#camp-grid [name="plate_mm"]', "20, x")
    page.click("#camp-start")
    page.wait_for_selector('#camp-grid label.has-error[data-path="plate_mm"]', timeout=5000)
    with srv.client() as c:
        assert c.get("/api/campaigns").json() == [] and [r["id"] for r in c.get("/api/runs").json()] == [rid]
    # a fit without ticked runs says what to do
    page.click("#runs-clear")
    page.click("#fit-model")
    page.wait_for_function("document.querySelector('#fit-form .form-error').textContent.includes('tick')", timeout=5000)
    screenshot(page, "forms")
    assert not errors, errors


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
    page.wait_for_selector(f'#review-bar[data-review-run="{a}"]', timeout=10000)
    # the first 10 s of run a, from the server, in the same charts
    page.wait_for_function(
        "window.smasense.review && window.smasense.review.view && "
        "document.getElementById('chart-T').data[0].x.length > 10 && "
        "document.getElementById('chart-T').data[0].x[0] === window.smasense.review.view.t[0]",
        timeout=10000,
    )
    x = page.evaluate("document.getElementById('chart-T').data[0].x")
    assert a0 <= x[0] and x[-1] <= a0 + 10.0 + 1e-9
    assert page.text_content('#review-dl [data-info="kind"]') == "manual"
    assert page.text_content('#review-dl [data-info="rig (provenance)"]').count("sim") >= 1
    # scrub to the end
    page.evaluate("(() => { const s = document.getElementById('review-scrub'); s.value = s.max;"
                  " s.dispatchEvent(new Event('input')); })()")
    page.wait_for_function("(() => { const x = document.getElementById('chart-T').data[0].x;"
                           f" return x.length && x[x.length - 1] > {a0 + 19}; }})()", timeout=10000)
    # replay from the start at 30x: the cursor moves on its own and stops at the end
    page.evaluate("(() => { const s = document.getElementById('review-scrub'); s.value = s.min;"
                  " s.dispatchEvent(new Event('input')); })()")
    page.select_option("#review-speed", "30")
    page.click("#review-play")
    page.wait_for_function(f"window.smasense.review.cursor > {a0 + 15}", timeout=10000)
    page.wait_for_selector('#review-play[data-playing="false"]', timeout=15000)
    # overlay run b aligned at the operator's note: shifted by the notes' times on the two clocks
    page.select_option("#review-align", "note")
    page.select_option("#review-overlay", str(b))
    page.wait_for_function("document.getElementById('chart-T').data[1] && "
                           "document.getElementById('chart-T').data[1].x.length > 10", timeout=10000)
    assert abs(float(page.get_attribute("#review-bar", "data-overlay-offset")) - ((b0 + 6.0) - (a0 + 4.0))) < 1e-6
    assert page.evaluate("document.getElementById('chart-T').data[1].name") == "T (overlay)"
    screenshot(page, "replay")
    page.click("#review-live")
    page.wait_for_function("window.smasense.review === null", timeout=5000)
    assert not page.is_visible("#review-bar")
    page.wait_for_function("document.getElementById('chart-T').data[1].x.length === 0", timeout=10000)
    assert not errors, errors


def test_a_fold_that_extrapolates_is_marked_on_the_page(browser, start_server, tmp_path):
    # a run that starts cold: the first contiguous fold's temperatures lie below what the others trained on
    import subprocess
    import sys

    csv = tmp_path / "cold.csv"
    subprocess.run([sys.executable, "-m", "smasense.cli", "simulate", "--t-max", "130", "--duration", "240",
                    "--hold-s", "20", "--seed", "3", "--out", str(csv), "--quiet"], check=True, timeout=120)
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
