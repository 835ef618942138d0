"""The dashboard in real Chromium (Debian's, driven by Python playwright): the live view, runs, the
simulator's controls, notes, tokens and forms. The estimator views and the review of recorded runs are in
test_dashboard_review.py (a file each, so the two run on both workers)."""

import pytest

from tests.browser.pages import last_T, open_dashboard, ready, screenshot, tick
from tests.waiting import wait_for

pytestmark = pytest.mark.browser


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
    # Plotly's toolbar, shown on hover, covers no part of the longest chart title (issue 47)
    page.hover("#chart-T .plotly")
    page.wait_for_selector("#chart-T .modebar-container .modebar", state="visible", timeout=10000)
    overlap = page.evaluate("""(() => {
      const a = document.querySelector('#chart-T .gtitle').getBoundingClientRect();
      const b = document.querySelector('#chart-T .modebar').getBoundingClientRect();
      return a.width > 0 && b.width > 0 && a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom;
    })()""")
    assert overlap is False, "the toolbar covers the title"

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
    # long enough to stop on a loaded machine: 3 x 3600 s is 108 s at 100x (3 x 600 s, 18 s, once ended
    # before the page's waits below had let the stop be clicked)
    page.fill('[name="params.hold_s"]', "3600")
    page.fill('[name="params.n_setpoints"]', "3")
    page.click("#start-run")
    page.wait_for_function("document.getElementById('run-progress').value > 20", timeout=20000)
    assert "setpoint" in page.text_content("#run-progress-text")
    # the charts redraw at most once per eight times their last draw's cost (charts.js, DRAW_BUDGET): on a
    # loaded machine at 100x a draw has taken seconds, and 10 s once passed with the setpoint not yet drawn
    # (CI, 2026-12-25); the bound is the run's own, as for the waits above
    try:
        page.wait_for_function(
            "(() => { const y = document.getElementById('chart-theta').data.find((d) => d.name === 'setpoint').y;"
            " return y.length > 0 && y[y.length - 1] !== null; })()",
            timeout=30000,
        )
    except Exception as exc:  # what the page held and drew, for the failure's report
        seen = page.evaluate(
            "(() => { const s = window.smasense, y = s.series.setpoint || [];"
            " const d = document.getElementById('chart-theta').data.find((t) => t.name === 'setpoint').y;"
            " return {buffered: s.t.length, last_setpoints: y.slice(-3), drawn: d.slice(-3), dirty: s.dirty,"
            " stream_run: s.streamRun, frame_ms: s.frameMs.slice(-5)}; })()"
        )
        raise AssertionError(f"the setpoint was not drawn: {seen}") from exc
    # the click's own wait for navigations it might start is a round trip to a renderer that, at 100x on a
    # loaded machine, once took over 30 s to answer (CI, 2026-12-25): the page's answer is waited on below
    page.click("#stop-run", no_wait_after=True)
    # the record is finished behind the run's samples (at 100x a loaded machine's recorder has been seconds
    # behind) and the page's rig poll reads it again until it is, if the stream's run_ended is late: the run's
    # own bound
    page.wait_for_function("document.getElementById('run-msg').textContent.match(/run \\d+ (stopping|stopped)/)",
                           timeout=30000)
    try:
        page.wait_for_function(
            "document.getElementById('run-progress-text').textContent.includes('stopped')", timeout=30000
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
