"""The browser tests' Chromium: Debian's, driven by Python playwright (never a downloaded browser)."""

import pytest

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def chromium(chromium_path):
    """One Chromium per test file (a launch costs about a second of CPU on these two cores)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium_path, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def browser(chromium):
    """The file's Chromium; every page (and its context) a test opened is closed after it, so no page
    of an earlier test keeps streaming, reconnecting or drawing while the next one runs."""
    yield chromium
    for context in list(chromium.contexts):
        context.close()
