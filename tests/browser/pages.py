"""What the dashboard's browser tests do on a page: open it ready, tick runs, wait for a fit's reply,
take the README's screenshots."""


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
    stops saying "…" once it has it; a job's Cancel button goes once it ends), however long the work takes
    (pytest's timeout bounds it), then for ``condition``, which the reply draws within ``timeout_ms``."""
    page.wait_for_function("!document.getElementById('fit-msg').textContent.endsWith('…') && "
                           "!document.querySelector('#fit-msg .job-cancel')", timeout=0)   # a job: until it ends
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
