"""The page in issue 10's terms: examples/clinical_case.json entered in clinical mode,
planned as a fixator prescription with dates and strut colours, the mounting check and the
remaining deformity per day shown; a bad clinical entry refused at its field; a follow-up
entered through the form continues the day numbering."""

from __future__ import annotations

import io
from typing import Any

from page_support import Server, clinical_case, save_shot, type_case, type_clinical
from playwright.sync_api import expect

PLAN_TIMEOUT_MS = 150_000
COLOURS = ["red", "orange", "yellow", "green", "blue", "purple"]


def test_clinical_entry_planned_with_track_and_dates(open_page: Any, server: Server) -> None:
    page, _watch = open_page()
    case = clinical_case()
    type_clinical(page, case)
    expect(page.locator("#fs-start")).to_be_hidden()  # derived, not typed
    # a nerve on the fragment at 0.8 mm/day and one strut size, through their list buttons
    page.click("#add-structure")
    row = '[data-field="structures_at_risk[0].{}"]'
    page.fill(row.format("name"), "peroneal nerve")
    page.select_option(row.format("location"), "fragment")
    for i, v in enumerate([40, 0, -30]):
        page.fill(row.format(f"point_mm[{i}]"), str(v))
    page.fill(row.format("rate_mm_per_day"), "0.8")
    page.click("#add-size")
    size = '[data-field="robot.strut_sizes[0].{}"]'
    for key, value in [("name", "standard"), ("colour", "blue")]:
        page.fill(size.format(key), value)
    for key, value in [("length_min_mm", 560), ("length_max_mm", 760), ("graduation_mm", 0.5)]:
        page.fill(size.format(key), str(value))
    page.fill('[data-field="start_date"]', "2027-03-01")
    for i, colour in enumerate(COLOURS):
        page.fill(f'[data-field="strut_colours[{i}]"]', colour)
    page.select_option("#opt-schedule", "fixator")
    page.locator("#opt-seed").fill("0")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.ok", timeout=PLAN_TIMEOUT_MS)

    result = page.locator("#result")
    case_id, plan_id = result.get_attribute("data-case-id"), result.get_attribute("data-plan-id")
    with server.api() as api:
        stored = api.get(f"/cases/{case_id}").json()["case"]
        plan = api.get(f"/plans/{plan_id}").json()
        direct = api.post("/cases", json=case).json()["case"]  # the example as a file gives
    assert plan["verdict"] == "certified", plan.get("verdict_reason")
    # the form's clinical entry derives the same poses as the example file
    for key in ("start", "goal"):
        for part in ("position_mm", "euler_deg"):
            assert stored[key][part] == direct[key][part], (key, part)
    assert stored["start_date"] == "2027-03-01" and stored["strut_colours"] == COLOURS
    assert stored["structures_at_risk"][0]["point_mm"] == [40, 0, -30]
    assert stored["robot"]["strut_sizes"][0]["name"] == "standard"
    assert plan["schedule"]["duration_set_by"].startswith("structure 'peroneal nerve'")
    expect(page.locator("#schedule-summary")).to_contain_text("structure 'peroneal nerve'")
    expect(page.locator("#schedule-table thead")).to_contain_text("strut sizes")
    derived = page.locator("#derived")
    expect(derived).to_contain_text("derived from the clinical entry")
    expect(derived).to_contain_text(f"{stored['start']['position_mm'][2]:.3f}"[:6])

    # the mounting check and the deformity track, in clinical words
    expect(page.locator("#mounting-message")).to_contain_text("within the tolerance")
    sched = plan["schedule"]
    track = plan["deformity_track"]
    assert track["kind"] == "fixator"
    rows = page.locator("#track-table tbody tr")
    assert rows.count() == len(track["day"]) == sched["total_days"] + 1
    expect(rows.first).to_contain_text("6.00° varus")
    expect(rows.first).to_contain_text("8.00° external")
    expect(rows.first).to_contain_text("5.00 mm short")
    # dates and colours in the prescription table
    table = page.locator("#schedule-table")
    expect(table.locator("thead")).to_contain_text("strut 1 (red)")
    expect(table.locator("tbody tr").first).to_contain_text("2027-03-01")
    save_shot(page.screenshot(full_page=True), "page-clinical.png")
    expect(page.locator("#followup")).to_be_visible()


def test_bad_clinical_entry_shown_at_its_field(open_page: Any, server: Server) -> None:
    page, watch = open_page(width=640, height=400, scale=2)  # 200 % zoom of 1280x800
    watch.expect_status(422)
    case = clinical_case()
    case["clinical"]["deformity"]["ap_angulation"] = {"deg": 95, "label": "varus"}
    type_clinical(page, case)
    with server.api() as api:
        before = api.get("/cases").json()["count"]
    page.click("#plan-button")
    box = page.locator('[data-field="clinical.deformity.ap_angulation.deg"]')
    expect(box).to_have_attribute("aria-invalid", "true", timeout=20_000)
    message = page.locator('.field-error[data-for-field^="clinical.deformity.ap_angulation"]')
    expect(message).to_contain_text("95")
    summary = page.locator("#error-summary")
    expect(summary).to_contain_text("clinical.deformity.ap_angulation.deg")
    focused = page.evaluate("document.activeElement.dataset.field")
    assert focused == "clinical.deformity.ap_angulation.deg"
    # the clinical form at 200 %: no sideways scrolling; the mode switch from the keyboard
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    page.focus("#mode-clinical")
    page.keyboard.press("ArrowUp")  # radio group: the arrow keys choose
    expect(page.locator("#fs-clinical")).to_be_hidden()
    expect(page.locator("#fs-start")).to_be_visible()
    with server.api() as api:
        assert api.get("/cases").json()["count"] == before  # nothing stored


def test_follow_up_through_the_form_continues_the_days(open_page: Any, server: Server) -> None:
    # the clinical example's derived poses typed as a poses case (a follow-up of a case with a
    # clinical entry is refused by the API for now: its new version keeps the entry, whose
    # derived start disagrees with the measured one), planned, followed up on day 30
    with server.api() as api:
        derived = api.post("/cases", json=clinical_case()).json()["case"]
    case = {k: derived[k] for k in ("name", "start", "goal", "workspace", "obstacles")}
    case["robot"] = {k: derived["robot"][k] for k in ("base_radius_mm", "platform_radius_mm")}
    page, _watch = open_page()
    type_case(page, case)
    page.select_option("#opt-schedule", "fixator")
    page.locator("#opt-seed").fill("0")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.ok", timeout=PLAN_TIMEOUT_MS)
    plan_id = page.locator("#result").get_attribute("data-plan-id")
    with server.api() as api:
        sched = api.get(f"/plans/{plan_id}").json()["schedule"]
    # follow-up on day 30: the readings of that day, the pose the prescription expected
    day = 30
    page.fill("#fu-day", str(day))
    page.click("#fu-fill")
    expected = [r for r in sched["rows"] if r["day"] <= day][-1]
    for i, v in enumerate(expected["readings_mm"]):
        box = page.locator(f'#followup-form [data-field="strut_readings_mm[{i}]"]')
        assert float(box.input_value()) == v
    pos = page.locator('#followup-form [data-field="measured_pose.position_mm[0]"]')
    assert pos.input_value() != "", "the rows carry the pose the prescription expects"
    page.click("#fu-button")
    answered = "#fu-verdict.ok, #fu-error-summary:not([hidden])"
    page.wait_for_selector(answered, timeout=PLAN_TIMEOUT_MS)
    refused = page.locator("#fu-error-summary")
    assert refused.is_hidden(), refused.inner_text()
    body = page.locator("#fu-table tbody tr")
    heads = page.locator("#fu-table thead th").all_inner_texts()
    column = heads.index("phase") + 1
    phases = body.locator(f"td:nth-child({column})").all_inner_texts()
    days = [int(t) for t in body.locator("th").all_inner_texts()]
    assert days == sorted(days) and days[0] == 0
    first_new = next(d for d, ph in zip(days, phases, strict=True) if ph.startswith("correction"))
    assert first_new == day + 1
    assert any(ph.startswith("follow-up") for ph in phases)
    assert max(days) >= day + 1
    expect(page.locator("#fu-summary")).to_contain_text(f"day {day} of plan {plan_id}")
    save_shot(page.screenshot(full_page=True), "page-clinical-followup.png")
    # its print view: the continued prescription, history and correction rows
    page.emulate_media(media="print")
    save_shot(page.screenshot(), "page-clinical-followup-print.png")
    from pypdf import PdfReader

    reader = PdfReader(io.BytesIO(page.pdf(format="A4")))
    text = " ".join(pg.extract_text() for pg in reader.pages)
    assert "Strut adjustment prescription" in text and f"Follow-up day {day} of plan" in text
    assert "history" in text and "correction" in text and "CERTIFIED" in text


def test_loaded_case_keeps_the_keys_the_form_does_not_show(open_page: Any, server: Server) -> None:
    # the clinical example with a key the form has no field for, put into the form as a
    # stored case is: the signed mounting offsets shown with labels, the rest kept
    page, _watch = open_page()
    case = clinical_case()
    case["clinical"]["deformity"]["ap_translation_mm"] = -3  # = 3 mm lateral, signed
    del case["clinical"]["deformity"]["ap_translation"]
    case["robot"] = {"strut_sizes": [{"name": "std", "length_min_mm": 560, "length_max_mm": 760}]}
    case["robot"]["strut_start_sizes"] = ["std"] * 6
    page.evaluate("c => import('/static/js/form.js').then((m) => m.fillCase(c))", case)
    expect(page.locator("#fs-clinical")).to_be_visible()
    label = page.locator('[data-field="clinical.deformity.ap_translation.label"]')
    assert label.input_value() == "lateral"
    magnitude = page.locator('[data-field="clinical.deformity.ap_translation.mm"]')
    assert magnitude.input_value() == "3"
    page.select_option("#opt-schedule", "")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.neutral, #verdict.ok", timeout=PLAN_TIMEOUT_MS)
    case_id = page.locator("#result").get_attribute("data-case-id")
    with server.api() as api:
        stored = api.get(f"/cases/{case_id}").json()["case"]
        direct = api.post("/cases", json=case).json()["case"]
    assert stored["robot"]["strut_start_sizes"] == ["std"] * 6  # kept, not shown
    assert stored["clinical"]["deformity"]["ap_translation"] == {"mm": 3, "label": "lateral"}
    assert stored["start"] == direct["start"] and stored["goal"] == direct["goal"]
