"""The clinician page in a real browser: the paper case typed in, planned, certified, its
prescription downloaded and printed; refused entries shown at their fields; keyboard use and
200 % zoom."""

from __future__ import annotations

import datetime as dt
import io
import re
import unicodedata
from typing import Any

from page_support import Server, flatten, paper_case, save_shot, type_case
from playwright.sync_api import expect

PLAN_TIMEOUT_MS = 120_000


def test_paper_case_typed_planned_certified_csv_and_print(open_page: Any, server: Server) -> None:
    page, _watch = open_page()
    case = paper_case()
    type_case(page, case)
    page.select_option("#opt-schedule", "fixator")
    page.locator("#opt-seed").fill("0")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.ok", timeout=PLAN_TIMEOUT_MS)

    result = page.locator("#result")
    case_id, plan_id = result.get_attribute("data-case-id"), result.get_attribute("data-plan-id")
    with server.api() as api:
        stored = api.get(f"/cases/{case_id}").json()["case"]
        plan = api.get(f"/plans/{plan_id}").json()
        csv_api = api.get(f"/plans/{plan_id}/schedule", params={"format": "csv"}).text
    # what was typed is exactly the paper case
    typed = flatten(stored)
    for field, value in flatten(case).items():
        assert typed[field] == value, field
    assert plan["verdict"] == "certified"

    # results: verdict, figures, every certificate condition with its margin, the plot
    assert page.inner_text("#verdict").startswith("CERTIFIED")
    summary = page.inner_text("#summary")
    assert f"{plan['path_length_mm']:.3f}".rstrip("0") in summary
    assert f"{plan['path_nodes']} / {plan['total_nodes']}" in summary
    assert "FK deviation" in summary
    rows = page.locator("#certificate tbody tr")
    assert rows.count() == len(plan["certificate"]["conditions"]) == 18
    assert page.locator("#certificate tbody tr.failed").count() == 0
    obstacle = page.locator('#certificate tr[data-condition="obstacle_clearance"]').inner_text()
    assert "keep-out" in obstacle and "mm" in obstacle
    assert page.locator("#rod-plot svg polyline.rod").count() == 6

    # the prescription table: day 0 as mounted, then the API's rows in order
    sched = plan["schedule"]
    body = page.locator("#schedule-table tbody tr")
    assert body.count() == len(sched["rows"]) == sched["total_days"] + 1
    assert "as mounted" in body.nth(0).inner_text()
    assert sched["rows"][1]["order"] in body.nth(1).inner_text()
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    page.evaluate("window.scrollTo(0, 0)")
    save_shot(page.screenshot(), "page.png")
    save_shot(page.locator("#result").screenshot(), "page-result.png")

    # CSV download: the API's CSV, header and one row per session after day 0
    with page.expect_download() as info:
        page.click("#download-csv")
    download = info.value
    text = open(download.path(), encoding="utf-8").read()  # noqa: SIM115
    assert download.suggested_filename == f"schedule-{plan_id}.csv"
    assert text == csv_api
    lines = text.strip().splitlines()
    assert lines[0].startswith("day,session,order,strut1_mm,strut2_mm")
    assert len(lines) == 1 + len(sched["rows"])
    assert lines[1].startswith("0,0,,") and lines[2].startswith(f"1,1,{sched['rows'][1]['order']},")

    # the print view reads as a prescription
    page.emulate_media(media="print")
    page.evaluate("window.scrollTo(0, 0)")
    save_shot(page.screenshot(), "page-print.png")
    pdf = page.pdf(format="A4")
    from pypdf import PdfReader

    pages = PdfReader(io.BytesIO(pdf)).pages
    text = unicodedata.normalize("NFKC", "\n".join(p.extract_text() for p in pages))  # ligatures
    flat = re.sub(r"\s+", "", text)
    assert "Strut adjustment prescription" in text
    assert "Certificate verdict: CERTIFIED" in text
    assert f"Case paper (case {case_id}" in text
    assert f"Date printed {dt.date.today().isoformat()}" in text
    assert "struts 569–800 mm" in text
    assert f"{sched['total_days']} days" in text
    assert sched["rows"][1]["order"] in flat and sched["rows"][-1]["order"] in flat
    assert "Checked and approved by" in text
    assert "Load the paper case" not in text and "Keep-out spheres" not in text
    page.emulate_media(media="screen")


def test_refused_entries_shown_at_their_fields(open_page: Any, server: Server) -> None:
    page, watch = open_page()
    watch.expect_status(422)
    with server.api() as api:
        cases_before = api.get("/cases").json()["count"]
    page.click("#load-paper")
    expect(page.locator('[data-field="name"]')).to_have_value("paper")

    # shape problems: a sphere radius below 0, rod minimum above the maximum
    page.locator('[data-field="obstacles[0].radius_mm"]').fill("-1")
    page.locator('[data-field="robot.rod_length_min_mm"]').fill("900")
    page.click("#plan-button")
    radius_error = page.locator('.field-error[data-for-field="obstacles[0].radius_mm"]')
    radius_error.wait_for()
    assert (
        "greater than or equal to 0.01" in radius_error.inner_text()
        and "value -1" in radius_error.inner_text()
    )
    radius = page.locator('[data-field="obstacles[0].radius_mm"]')
    assert radius.get_attribute("aria-invalid") == "true"
    assert radius_error.get_attribute("id") in radius.get_attribute("aria-describedby")
    rod_error = page.locator('.field-error[data-for-field="robot.rod_length_max_mm"]')
    assert "must be above rod_length_min_mm 900" in rod_error.inner_text()
    # the message sits right after the field it names, inside the robot's fieldset
    assert page.locator("#fs-robot .field-error").count() == 1
    assert page.evaluate("document.activeElement.getAttribute('aria-invalid')") == "true"
    assert "2 problems" in page.inner_text("#error-summary")

    # reachability: the start pose out of reach (workspace, rods 4 and 5 too long)
    radius.fill("7.5")
    page.locator('[data-field="robot.rod_length_min_mm"]').fill("569")
    page.locator('[data-field="start.position_mm[2]"]').fill("700")
    page.click("#plan-button")
    page.locator('.field-error[data-for-field="start.position_mm"]').wait_for()
    start = page.locator("#fs-start").inner_text()
    assert "outside the workspace [540.0, 620.0] mm" in start
    assert "rod 4 length 829.2 mm exceeds the 800 mm maximum at the start pose" in start
    assert page.locator("#fs-robot .field-error").count() == 0  # the old messages are gone
    assert page.locator("#fs-goal .field-error").count() == 0

    # a plan option the API refuses is shown at the option
    page.locator('[data-field="start.position_mm[2]"]').fill("560")
    page.locator("#opt-seed").fill("-1")
    page.click("#plan-button")
    seed_error = page.locator('#plan-form .field-error[data-for-field="seed"]')
    seed_error.wait_for()
    assert "greater than or equal to 0" in seed_error.inner_text()
    assert "plan options: 1 problem" in page.inner_text("#plan-error-summary")
    assert page.locator("#error-summary").is_hidden()  # the case itself was accepted
    save_shot(page.screenshot(full_page=True), "page-error.png")
    with server.api() as api:  # only the corrected case was stored (once), no plan made
        assert api.get("/cases").json()["count"] == cases_before + 1
    assert any(code == 422 for code, _ in watch.statuses)


def test_keyboard_and_zoom(open_page: Any, server: Server) -> None:
    # 200 % zoom of a 1280x800 window: 640x400 CSS pixels at device scale 2
    page, _watch = open_page(width=640, height=400, scale=2)
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.className") == "skip"
    # the example loads from the keyboard alone
    page.focus("#load-paper")
    page.keyboard.press("Enter")
    expect(page.locator('[data-field="name"]')).to_have_value("paper")
    # a sphere is added and removed from the keyboard; focus goes where the work continues
    page.focus("#add-obstacle")
    page.keyboard.press("Enter")
    assert page.locator("#obstacle-list > li").count() == 2
    assert page.evaluate("document.activeElement.dataset.field") == "obstacles[1].name"
    page.focus("#obstacle-list > li:nth-child(2) button.remove")
    page.keyboard.press("Enter")
    assert page.locator("#obstacle-list > li").count() == 1

    # focus is visible on keyboard focus
    page.focus("#plan-button")
    page.keyboard.press("Shift+Tab")
    page.keyboard.press("Tab")
    outline = page.evaluate("getComputedStyle(document.activeElement).outlineStyle")
    assert page.evaluate("document.activeElement.id") == "plan-button" and outline != "none"

    # every control has a name; no control is clipped and the form does not overflow sideways
    unnamed = page.evaluate(
        """() => [...document.querySelectorAll('input:not([type=hidden]), select, textarea')]
            .filter(e => !e.closest('[hidden]') && e.labels.length === 0
                         && !e.getAttribute('aria-label'))
            .map(e => e.dataset.field || e.id)"""
    )
    assert unnamed == []
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    clipped = page.evaluate(
        """() => [...document.querySelectorAll('#case-form input, #case-form button,'
                + ' #plan-form input, #plan-form select, #plan-form button')]
            .filter(e => e.offsetParent !== null && e.type !== 'hidden')
            .filter(e => { const r = e.getBoundingClientRect();
                           return r.left < 0 || r.right > window.innerWidth + 0.5; })
            .map(e => e.dataset.field || e.id || e.textContent)"""
    )
    assert clipped == []
    page.evaluate("window.scrollTo(0, 0)")
    save_shot(page.screenshot(), "page-zoom200.png")

    # a robot plan from the keyboard: its trajectory summary and table, still no sideways scroll
    page.focus("#plan-button")
    page.keyboard.press("Enter")
    page.wait_for_selector("#verdict.ok", timeout=PLAN_TIMEOUT_MS)
    assert page.evaluate("document.activeElement.id") == "verdict"  # focus moves to the answer
    assert "robot: timed rod lengths" in page.inner_text("#schedule-summary")
    plan_id = page.locator("#result").get_attribute("data-plan-id")
    with server.api() as api:
        sched = api.get(f"/plans/{plan_id}/schedule").json()
    rows = page.locator("#schedule-table tbody tr")
    # one row a second (every sample_rate_hz-th sample) and the last sample
    n = sched["n_samples"]
    assert rows.count() == len(range(0, n, 10)) + (1 if (n - 1) % 10 else 0)
    last = rows.nth(rows.count() - 1).inner_text()
    assert f"{sched['rod_lengths_mm'][-1][0]:.3f}" in last
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")

    # the 3D view: the viewer's frame when the server offers one, else a plain notice
    status = page.locator("#view3d-status")
    status.wait_for()
    page.locator("#view3d-status[data-state]").wait_for()
    if server.offers("/api/v1/scene") and status.get_attribute("data-state") == "available":
        assert page.locator("#scene-frame").count() == 1
    else:
        assert status.inner_text().startswith("3D view unavailable")
        assert page.locator("#scene-frame").count() == 0
