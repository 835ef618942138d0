"""The dashboard on a rig with several actuators (``--rig sim:two-limbs``): charts from the stream's
columns, a contact indicator per limb, each coil's supervisor and voltage, forms that name the limb."""

import pytest

from tests.browser.pages import open_dashboard
from tests.waiting import wait_for

pytestmark = pytest.mark.browser

ACTS = ["limb0_fwd", "limb0_rev", "limb1_fwd", "limb1_rev"]
INLINE_MODEL = {"a1": 0.9985, "a2": 0.0693, "a3": 0.0012, "dt_s": 0.05}


def traces(page, chart: str) -> list[str]:
    return page.evaluate(f"() => document.getElementById('{chart}').data.filter((t) => !t.name.endsWith('(overlay)'))"
                         ".map((t) => t.name)")


def test_two_limbs_page_per_limb_and_per_coil(browser, start_server):
    srv = start_server(args=["--rig", "sim:two-limbs", "--sim-speed", "20", "--seed", "5"])
    page, errors = open_dashboard(browser, srv)
    # each coil's thermocouple and its wire's estimate (empty until a two-node model is active), and their overlays
    page.wait_for_function("document.getElementById('chart-T').data.length === 16", timeout=15000)
    assert traces(page, "chart-T") == [f"T.{a}" for a in ACTS] + [f"T_wire_hat.{a}" for a in ACTS]
    assert traces(page, "chart-theta") == ["theta.limb0", "theta.limb1", "setpoint.limb0", "setpoint.limb1",
                                           "theta_hat.limb0", "theta_hat.limb1"]
    assert traces(page, "chart-u") == [f"u.{a}" for a in ACTS]
    page.wait_for_function("document.getElementById('chart-T').data[3].x.length > 10", timeout=15000)
    # at 1400 px nothing the operator uses is cut off, and no legend covers its chart's title
    page.wait_for_selector('#actuators tr[data-actuator="limb1_rev"] .act-apply', timeout=10000)
    beyond = page.evaluate("() => [...document.querySelectorAll('button, input, select')].filter((e) => {"
                           " const r = e.getBoundingClientRect(); return r.width > 0 && r.right > innerWidth + 0.5; })"
                           ".map((e) => e.id || e.className)")
    assert beyond == [] and page.evaluate("document.documentElement.scrollWidth") <= 1400
    covered = page.evaluate(
        "() => [...document.querySelectorAll('.js-plotly-plot')].filter((p) => {"
        " const t = p.querySelector('.gtitle'), l = p.querySelector('.legend');"
        " if (!t || !l) return false; const a = t.getBoundingClientRect(), b = l.getBoundingClientRect();"
        " return a.right > b.left && b.right > a.left && a.bottom > b.top && b.bottom > a.top; })"
        ".map((p) => p.id)"
    )
    assert covered == []

    # a contact indicator per limb, and the page-level one
    page.wait_for_selector('#contact-limbs [data-limb="limb1"]', timeout=10000)
    limbs = page.eval_on_selector_all("#contact-limbs [data-contact-state]",
                                      "els => els.map((e) => [e.dataset.limb, e.dataset.contactState])")
    assert limbs == [["limb0", "unknown"], ["limb1", "unknown"]]
    assert page.get_attribute("#contact", "data-contact-state") == "unknown"
    # each limb has a coil on each side: the reflex may retract with the opposite coil
    page.wait_for_selector("#reflex-retract-row:not(.hidden)", timeout=10000)

    # each coil's own voltage, applied by name
    assert page.is_hidden("#voltage-input")
    row = '#actuators tr[data-actuator="limb1_rev"]'
    page.wait_for_selector(row, timeout=10000)
    assert page.eval_on_selector_all("#actuators tbody tr", "rs => rs.map((r) => r.dataset.actuator)") == ACTS
    page.fill(f"{row} .act-V", "1.5")
    page.click(f"{row} .act-apply")
    with srv.client() as c:
        manual = wait_for(lambda: (m := c.get("/api/rig").json()["manual_V"])["limb1_rev"] == 1.5 and m,
                          "the per-actuator voltage", 10)
        assert manual["limb0_fwd"] == 0.0
        page.wait_for_function("parseFloat(document.querySelector('#actuators tr[data-actuator=\"limb1_rev\"] .act-T')"
                               ".textContent) > 30", timeout=20000)

        # the simulator's plate is placed on a named limb and side
        page.select_option("#sim-limb", "limb1")
        page.select_option("#sim-side", "-1")
        page.fill("#plate-input", "30")
        page.click("#set-plate")
        wait_for(lambda: c.get("/api/rig").json()["sim"]["plates"]["limb1"] == {"plate_mm": 30.0, "side": -1},
                 "the plate on limb1", 10)
        assert c.get("/api/rig").json()["sim"]["plates"]["limb0"] is None
        # the server's state changes before the page has its answer: wait for the page's message itself
        page.wait_for_function(
            "document.getElementById('sim-msg').textContent.includes('limb1: plate at 30 mm on side −1')", timeout=10000
        )

        # the babbling form is the per-limb one; a babbling run shows each coil's supervisor
        page.select_option("#run-kind", "babbling")
        page.wait_for_selector('#run-form [data-path="params.limbs"]', timeout=10000)
        assert page.is_visible('#run-form [data-path="params.mode"]')
        # the campaign names its limb and side, and shares the per-limb babbling parameters
        assert page.is_visible('#camp-grid [data-path="limb"]') and page.is_visible('#camp-grid [data-path="side"]')
        # parts of the rig are chosen from the layout's names, not typed
        def choices(selector):
            return page.eval_on_selector(selector, "s => [...s.options].map((o) => o.textContent)")
        assert choices('#camp-grid [name="limb"]') == ["default", "limb0", "limb1"]
        assert choices('#tm-fit-form [name="actuator"]') == ["default", *ACTS]
        assert choices('#run-form [name="params.limbs"]') == ["limb0", "limb1"]
        page.select_option('#run-form [name="params.limbs"]', ["limb1"])
        assert page.evaluate(
            "async () => (await import('/static/js/forms.js')).readForm(document.getElementById('run-form'))"
        )["limbs"] == ["limb1"]
        page.wait_for_selector(
            '#camp-params[data-several-actuators="true"] [data-path="params.mode"]', state="attached", timeout=10000
        )
        run = c.post("/api/runs", json={"kind": "babbling", "params": {
            "hold_s": 60, "n_setpoints": 10, "T_max": 90, "thermal_model": INLINE_MODEL}})
        assert run.status_code == 201, run.text
    page.wait_for_function(
        "[...document.querySelectorAll('#actuators .act-sup')]"
        '.every((td) => td.textContent.includes("T_max 90 °C on the thermocouple") && td.textContent.includes("run\'s")'
        ' && td.dataset.guard === "thermocouple")',
        timeout=15000,
    )
    page.wait_for_function("document.getElementById('run-progress-text').textContent.includes('setpoints limb0')",
                           timeout=15000)
    assert errors == []


def test_the_page_shows_the_wires_estimate_beside_the_thermocouple_and_what_each_coil_guards(browser, start_server):
    """One coil of the identified twin under a two-node model guarding the wire (docs/thermal.md): the readout
    and the temperature chart carry the estimate and the simulator's truth, the supervisor line and the
    coil's row say the wire is guarded."""
    from pathlib import Path

    from tests.waiting import wait_run

    twin = Path(__file__).resolve().parents[2] / "examples" / "twin_group_rig.toml"
    srv = start_server(args=["--sim-speed", "50", "--seed", "6", "--sim-params", str(twin)])
    with srv.client(timeout=60) as c:
        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {"hold_s": 12}}).json()
        assert wait_run(c, cal["id"], timeout_s=120)["status"] == "completed"
        tm = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "input": "P", "structure": "two_node"}).json()
        r = c.post(f"/api/thermal-models/{tm['id']}/activate", json={"T_max": 90, "guard": "wire"})
        assert r.status_code == 200, r.text
        c.post("/api/rig/output", json={"voltage": 4.0})
    page, errors = open_dashboard(browser, srv)
    page.wait_for_function("document.getElementById('supervisor').textContent.includes('guarding the wire')",
                           timeout=15000)
    # (a rig of several lists each coil's guard in its row: test_two_limbs_page_per_limb_and_per_coil)
    page.wait_for_function(
        "(() => { const d = document.getElementById('chart-T').data; const named = (n) => d.find((t) => t.name === n);"
        " const has = (t) => t && t.y.some((v) => v !== null && v > 40);"
        " return has(named('T_wire_hat')) && has(named('T_wire')); })()", timeout=15000)
    readout = page.text_content("#readout")
    assert "T̂ wire (observer)" in readout and "T wire (simulator's truth)" in readout
    assert not errors, errors


def test_the_status_line_shows_the_supplys_own_protection_on_emulated_hardware(browser, start_server, tmp_path):
    """``smasense emulate`` and ``serve --rig FILE``: the hardware rig programs the supply's over-voltage and
    over-current protection at connect and reads it back (docs/hardware.md); the page says what it read."""
    import signal
    import subprocess
    import sys

    rig_file = tmp_path / "emulated.toml"
    emu = subprocess.Popen([sys.executable, "-m", "smasense.cli", "emulate", "--rig-file", str(rig_file), "--seed", "4",
                            "--speed", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = emu.stdout.readline()                   # printed once every instrument is up
        assert "instruments up" in line and rig_file.exists(), line
        srv = start_server(args=["--rig", str(rig_file)])
        with srv.client() as c:
            prot = wait_for(lambda: c.get("/api/rig").json()["rig"].get("protection"), "the protection read back")
        (p,) = prot.values()
        page, errors = open_dashboard(browser, srv)
        page.wait_for_function("document.getElementById('st-rig').textContent.includes('supply protection')",
                               timeout=15000)
        text = page.text_content("#st-rig")
        assert f"OVP {p['ovp_V']} V" in text and "OCP" in text and "TRIPPED" not in text, text
        assert not errors, errors
    finally:
        emu.send_signal(signal.SIGTERM)
        assert emu.wait(timeout=10) == 0
