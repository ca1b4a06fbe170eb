"""The dashboard in a real browser: Playwright drives Debian's Chromium (no download, no network).

Given the live service of test_api.py (token set, embedded Dask cluster), when a
person loads the dashboard, types the token, submits a tiny still-water case
through the form and waits, then the run reaches `completed`, the eta(t) chart
is drawn as SVG paths, nothing was loaded from outside the service, and the
page raised no error. The screenshot goes to artifacts/dashboard.png (git-ignored;
CI keeps it).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from test_api import TOKEN, live_service

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium (make test installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def test_submit_through_the_form_and_see_the_chart(browser, request):
    from playwright.sync_api import expect

    live = live_service(request.config)
    page = browser.new_page(viewport={"width": 1440, "height": 1000})
    errors, outside = [], []
    # The page's CSP forbids eval, so waits use Playwright locators (page.wait_for_function would be refused).
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith((live.url, "data:")) else None)

    page.goto(live.url + "/", wait_until="domcontentloaded")
    page.wait_for_selector("#case option[value='still-water']", state="attached", timeout=30_000)
    expect(page.locator("#health-text")).to_contain_text("worker", timeout=30_000)

    # a write without the token is refused, and the page says why
    page.select_option("#case", "still-water")
    page.fill("#overrides", "duration = 0.2\nresolution.dx = 0.05")
    page.click("#submit-run")
    expect(page.locator("#run-message")).to_contain_text("token", timeout=15_000)

    # markup typed into a field is shown as text, never run
    page.fill("#token", TOKEN)
    page.dispatch_event("#token", "change")
    page.fill("#overrides", 'name = "<img src=x onerror=window.__xss=1>"')
    page.click("#submit-run")
    expect(page.locator("#run-message")).to_contain_text("name", timeout=15_000)
    expect(page.locator("#run-message")).to_have_class("message error")
    assert page.evaluate("window.__xss") is None
    assert page.locator("#run-message img").count() == 0

    page.fill("#overrides", "duration = 0.2\nresolution.dx = 0.05")
    page.click("#submit-run")
    expect(page.locator("#run-message")).to_contain_text("queued run", timeout=15_000)
    page.wait_for_selector("#run-detail[data-status='completed']", timeout=120_000)
    page.wait_for_selector("#run-charts svg path.series", timeout=30_000)
    n_paths = page.locator("#run-charts svg path.series").count()
    assert n_paths >= 1
    d = page.locator("#run-charts svg path.series").first.get_attribute("d")
    assert d.startswith("M") and d.count("L") > 5  # a drawn line, not an empty path
    assert page.locator("#runs-body tr").count() >= 1
    assert page.locator("#run-metrics tbody tr").count() >= 3

    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard.png"), full_page=True)

    # a resolution study through its form: metrics, charts, GCI table and the report's figures
    page.select_option("#study-case", "still-water")
    page.fill("#study-dx", "0.05, 0.045, 0.04")
    page.fill("#study-overrides", "duration = 0.1")
    page.click("#submit-study")
    expect(page.locator("#study-message")).to_contain_text("queued study", timeout=15_000)
    page.wait_for_selector("#study-detail[data-status='completed']", timeout=150_000)
    expect(page.locator("#study-runs tbody tr")).to_have_count(3, timeout=15_000)
    assert page.locator("#study-gci tbody tr").count() >= 1
    assert page.locator("#study-mae-chart svg path.series").count() >= 1  # still water: |drift| against dx0
    page.wait_for_selector("#study-figures img", timeout=30_000)
    page.wait_for_load_state("networkidle")
    assert page.locator("#study-figures img").evaluate_all("imgs => imgs.every(i => i.complete && i.naturalWidth > 0)")
    page.screenshot(path=str(ARTIFACTS / "dashboard-study.png"), full_page=True)
    assert not outside, f"the dashboard loaded something from elsewhere: {outside}"
    # the 401 of the first try is logged by Chromium as a failed resource; anything else is a bug
    assert [e for e in errors if "401" not in e and "422" not in e] == [], errors
    page.close()


def test_the_api_docs_work_offline(browser, request):
    """/docs (Swagger UI) and /redoc from the packaged assets, with every request off this service aborted."""
    from playwright.sync_api import expect

    live = live_service(request.config)
    context = browser.new_context()
    outside, errors = [], []
    context.route("**/*", lambda route: route.continue_() if route.request.url.startswith((live.url, "data:", "blob:"))
                  else (outside.append(route.request.url), route.abort()))
    page = context.new_page()
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" and "Content Security Policy" not in m.text
            else None)  # the CSP refusing ReDoc's logo (on its vendor's site) is the guard at work
    page.goto(live.url + "/docs", wait_until="domcontentloaded")
    expect(page.locator(".opblock").first).to_be_visible(timeout=30_000)
    paths = page.locator(".opblock-summary-path").all_inner_texts()
    for op in ("/api/runs", "/api/runs/{run_id}", "/api/studies", "/api/plan", "/api/health"):
        assert any(p.replace("\u200b", "") == op for p in paths), (op, paths)
    assert page.locator(".opblock-post").count() >= 3 and page.locator(".opblock-delete").count() >= 2

    page.goto(live.url + "/redoc", wait_until="domcontentloaded")
    expect(page.get_by_text("/api/runs").first).to_be_attached(timeout=30_000)
    assert not outside, f"the docs asked for something elsewhere: {outside}"
    assert errors == [], errors
    context.close()
