"""The Workflow view end to end on the simulator: a newcomer walks the paper's pipeline from an empty
database to live contact detection with the Start buttons alone, the view marking each step done
with links to its runs and models."""

import json

import pytest

from tests.browser.pages import open_dashboard, screenshot

pytestmark = pytest.mark.browser

STEPS = ["thermal_calibration", "thermal_fit", "supervisor", "babbling", "campaign", "contact_model", "threshold",
         "live_detection"]


def step(name: str) -> str:
    return f'.wf-step[data-step="{name}"]'


def start_step(page, name: str, fields: dict[str, str] | None = None, timeout_ms: int = 90000) -> None:
    """Type into the step's fields, press Start, and wait for the view to mark it done."""
    for path, value in (fields or {}).items():
        page.fill(f'{step(name)} input[data-field="{path}"]', value)
    page.click(f"{step(name)} button.wf-start")
    page.wait_for_selector(f'{step(name)}[data-done="true"]', timeout=timeout_ms)


def test_the_workflow_walks_the_pipeline_to_live_detection(browser, start_server):
    srv = start_server(args=["--sim-speed", "100", "--seed", "4"])
    page, errors = open_dashboard(browser, srv)
    page.wait_for_selector(f'{step("thermal_calibration")}[data-next="true"]', timeout=15000)
    assert "0 of 8 steps done" in page.text_content("#wf-summary")
    assert [li.get_attribute("data-step") for li in page.query_selector_all(".wf-step")] == STEPS
    # later steps say why they cannot start yet, and have no button
    assert "needs a completed thermal calibration" in page.text_content(step("thermal_fit"))
    assert page.locator(f"{step('babbling')} button.wf-start").count() == 0
    page.wait_for_function("document.getElementById('rig-name').textContent !== ''", timeout=10000)
    header = page.text_content("header")
    assert ".md" not in header and "simulated SMA limb" in header

    start_step(page, "thermal_calibration", {"params.hold_s": "6"})
    assert page.get_attribute(step("thermal_fit"), "data-next") == "true"
    start_step(page, "thermal_fit")
    assert "tau" in page.text_content(f"{step('thermal_fit')} .wf-results")
    start_step(page, "supervisor", {"T_max": "110"})
    # the supervisor card follows the rig's state, which reaches the page after the step's own reply: wait for it
    page.wait_for_function("document.getElementById('supervisor').dataset.supervisorState !== 'off'", timeout=15000)
    start_step(page, "babbling", {"params.duration_s": "40", "params.T_max": "110"})
    start_step(page, "campaign", {"plate_mm": "20, 30", "T_max": "110", "params.duration_s": "40"}, timeout_ms=120000)
    assert "plate 30 mm" in page.text_content(f"{step('campaign')} .wf-results")
    start_step(page, "contact_model", {"degree": "2"})
    assert "CV MAE" in page.text_content(f"{step('contact_model')} .wf-results")
    start_step(page, "threshold")
    start_step(page, "live_detection")
    page.wait_for_function("document.getElementById('wf-summary').dataset.done === '8'", timeout=10000)
    assert "the pipeline is complete" in page.text_content("#wf-summary")
    screenshot(page, "workflow", "#workflow")
    # live detection is on: the indicator reads a level, not 'unknown'
    page.wait_for_function(
        "['none', 'contact', 'high'].includes(document.getElementById('contact').dataset.contactState)", timeout=15000
    )

    # what the page did is what the database holds
    wf = json.loads(page.evaluate("fetch('/api/workflow').then((r) => r.text())"))
    assert all(s["done"] for s in wf["steps"]) and wf["next"] is None
    runs = json.loads(page.evaluate("fetch('/api/runs').then((r) => r.text())"))
    campaign = sorted(r["params"]["plate_mm"] for r in runs if "campaign_id" in r["params"])
    assert campaign == [20.0, 30.0]
    calibration = next(r for r in runs if r["kind"] == "thermal_calibration")
    assert calibration["params"]["hold_s"] == 6.0

    # each result links to it: a run opens in the replay, a model downloads
    page.click(f'{step("thermal_calibration")} a[data-open-run="{calibration["id"]}"]')
    page.wait_for_selector(f'#review-bar[data-review-run="{calibration["id"]}"]', timeout=10000)
    href = page.get_attribute(f"{step('live_detection')} .wf-results a", "href")
    model = json.loads(page.evaluate(f"fetch('{href}').then((r) => r.text())"))
    assert model["format"] == "smasense-model/1" and model["classifier"]["thresholds_N"]
    assert not errors, errors
