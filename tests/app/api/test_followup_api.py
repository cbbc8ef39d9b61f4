"""Follow-ups over the API: 202 job, continued prescription, the old plan and version unchanged,
422 naming field, value and limit."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from api_support import TOKEN, Recorder, make_client, paper_case
from fastapi.testclient import TestClient

from planning.pose import Pose
from planning.residual import compose, readings_on_day
from planning.robot import default_geometry, forward_kinematics

API = "/api/v1"
DAY = 100
M_TRUE = Pose.from_euler_deg([1.5, -1.0, 0.8], [1.0, -0.8, 0.6])


class Setup:
    def __init__(self, client: TestClient, recorder: Recorder) -> None:
        self.client, self.recorder = client, recorder
        r = client.post(f"{API}/cases", json=paper_case())
        assert r.status_code == 201, r.text
        self.case_id = r.json()["id"]
        r = client.post(f"{API}/cases/{self.case_id}/plans", json={"schedule": "fixator"})
        assert r.status_code == 202, r.text
        self.plan_id = r.json()["id"]
        assert recorder.run() == ["done"]
        self.plan = client.get(f"{API}/plans/{self.plan_id}").json()
        assert self.plan["ok"], self.plan.get("verdict_reason")
        self.readings = readings_on_day(self.plan["schedule"], DAY)
        ring = forward_kinematics(default_geometry(), self.readings, [10.0, 10.0, 560.0]).pose(0)
        self.measured = compose(ring, M_TRUE)

    def body(self, **change: Any) -> dict[str, Any]:
        out: dict[str, Any] = {
            "day": DAY,
            "strut_readings_mm": [float(x) for x in self.readings],
            "measured_pose": {
                "position_mm": [float(x) for x in self.measured.position_mm],
                "euler_deg": [float(x) for x in self.measured.euler_deg],
            },
        }
        out.update(change)
        return out


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Setup]:
    client, recorder = make_client(Path(tmp_path_factory.mktemp("followup")))
    with client:
        yield Setup(client, recorder)


def _problem(r: Any) -> dict[str, Any]:
    assert r.status_code == 422, r.text
    problems: list[dict[str, Any]] = r.json()["problems"]
    assert len(problems) == 1, problems
    return problems[0]


def test_invalid_follow_ups_name_field_value_and_limit_and_store_nothing(setup: Setup) -> None:
    c, url = setup.client, f"{API}/plans/{setup.plan_id}/follow-ups"
    version = c.get(f"{API}/cases/{setup.case_id}").json()["version"]
    queued = list(setup.recorder.ids)
    readings = [float(x) for x in setup.readings]
    p = _problem(c.post(url, json=setup.body(strut_readings_mm=[*readings[:5], 812.0])))
    assert (p["field"], p["value"], p["limit"]) == ("strut_readings_mm[5]", 812.0, 800.0)
    last = setup.plan["schedule"]["total_days"]
    p = _problem(c.post(url, json=setup.body(day=last + 1)))
    assert (p["field"], p["value"], p["limit"]) == ("day", last + 1, last)
    p = _problem(c.post(url, json=setup.body(strut_readings_mm=[570.0, 799.0] * 3)))
    assert p["field"] == "strut_readings_mm" and "no reachable frame pose" in p["message"]
    inside = {"position_mm": [5.0, 5.0, 580.0], "euler_deg": [0.0, 0.0, 0.0]}
    p = _problem(c.post(url, json=setup.body(measured_pose=inside)))
    assert p["field"] == "measured_pose.position_mm" and "keep-out" in p["message"]
    p = _problem(c.post(url, json=setup.body(options={"schedule": "robot"})))
    assert (p["field"], p["value"]) == ("options.schedule", "robot")
    assert c.post(f"{API}/plans/nope/follow-ups", json=setup.body()).status_code == 404
    # nothing was stored: no new case version, no job queued
    assert c.get(f"{API}/cases/{setup.case_id}").json()["version"] == version
    assert setup.recorder.ids == queued


def test_a_plan_without_a_prescription_cannot_be_followed_up(setup: Setup) -> None:
    c = setup.client
    r = c.post(f"{API}/cases/{setup.case_id}/plans", json={"seed": 1})
    assert setup.recorder.run() == ["done"]
    r = c.post(f"{API}/plans/{r.json()['id']}/follow-ups", json=setup.body())
    assert r.status_code == 409 and "no fixator prescription" in r.json()["error"]


def test_follow_up_continues_the_prescription_and_keeps_the_old_plan(setup: Setup) -> None:
    c = setup.client
    before_plan = c.get(f"{API}/plans/{setup.plan_id}").json()
    before_case = c.get(f"{API}/cases/{setup.case_id}", params={"version": 1}).json()
    r = c.post(f"{API}/plans/{setup.plan_id}/follow-ups", json=setup.body())
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert r.headers["Location"] == accepted["url"] == f"{API}/follow-ups/{accepted['id']}"
    queued = c.get(accepted["url"]).json()
    assert queued["job"]["state"] == "queued" and queued["prescription"] is None
    assert c.get(f"{accepted['url']}/prescription").status_code == 409
    assert setup.recorder.run() == ["done"]

    fu = c.get(accepted["url"]).json()
    assert fu["ok"] and fu["verdict"] == "certified", fu["verdict_reason"]
    assert fu["previous_plan"]["id"] == setup.plan_id and fu["day"] == DAY
    corr = fu["correction"]
    np.testing.assert_allclose(corr["reading_differences_mm"], 0.0, atol=1e-9)
    assert corr["residual_mm"] == pytest.approx(np.linalg.norm(M_TRUE.position_mm), abs=0.3)
    np.testing.assert_allclose(corr["mounting"]["position_mm"], M_TRUE.position_mm, atol=1e-6)

    rx = fu["prescription"]
    rows = rx["rows"]
    old_rows = setup.plan["schedule"]["rows"]
    history = [r for r in rows if r["phase"] == "history"]
    assert [h["readings_mm"] for h in history] == [
        o["readings_mm"] for o in old_rows if o["day"] <= DAY
    ]
    follow = [r for r in rows if r["phase"] == "follow-up"]
    assert len(follow) == 1 and follow[0]["day"] == DAY
    correction = [r for r in rows if r["phase"] == "correction"]
    assert correction[0]["day"] == DAY + 1 == rx["first_day"]
    assert [r["day"] - r["prescription_day"] for r in correction] == [DAY] * len(correction)
    assert rx["last_day"] == DAY + rx["correction_days"] == correction[-1]["day"]

    # the re-plan is an ordinary plan of the new case version, derived from the old plan
    new_plan = c.get(fu["plan_url"]).json()
    assert new_plan["derived_from"] == setup.plan_id and new_plan["case_version"] == 2
    assert new_plan["schedule"]["total_days"] == rx["correction_days"]
    v2 = c.get(f"{API}/cases/{setup.case_id}", params={"version": 2}).json()["case"]
    assert v2["start"] == setup.body()["measured_pose"]
    assert v2["follow_up"]["previous_plan_id"] == setup.plan_id
    assert v2["goal"] == before_case["case"]["goal"]
    # the old plan and its version are unchanged
    assert c.get(f"{API}/plans/{setup.plan_id}").json() == before_plan
    assert c.get(f"{API}/cases/{setup.case_id}", params={"version": 1}).json() == before_case
    csv = c.get(f"{accepted['url']}/prescription", params={"format": "csv"})
    assert csv.headers["content-type"].startswith("text/csv")
    lines = csv.text.splitlines()
    assert lines[0].startswith("day,session,order,phase,prescription_day,strut1_mm")
    assert len(lines) == 1 + len(rows) and lines[-1].startswith(f"{rx['last_day']},")
    assert c.get(f"{accepted['url']}/prescription").json() == rx
    listed = c.get(f"{API}/plans/{setup.plan_id}/follow-ups").json()
    assert listed["count"] == 1 and listed["items"][0]["id"] == accepted["id"]

    # a second follow-up, of the follow-up's plan: days count on from the first mounting
    second_day = DAY + 80  # away from the keep-out sphere (a start inside the buffer is 422)
    url2 = f"{API}/plans/{accepted['id']}/follow-ups"
    p = _problem(c.post(url2, json=setup.body(day=DAY - 1)))
    assert (p["field"], p["value"], p["limit"]) == ("day", DAY - 1, DAY)
    q2 = readings_on_day(rx, second_day)
    ring2 = forward_kinematics(default_geometry(), q2, setup.measured.position_mm).pose(0)
    a2 = compose(ring2, M_TRUE)
    body2 = {
        "day": second_day,
        "strut_readings_mm": [float(x) for x in q2],
        "measured_pose": {
            "position_mm": [float(x) for x in a2.position_mm],
            "euler_deg": [float(x) for x in a2.euler_deg],
        },
    }
    r = c.post(url2, json=body2)
    assert r.status_code == 202, r.text
    assert setup.recorder.run() == ["done"]
    fu2 = c.get(r.json()["url"]).json()
    assert fu2["ok"], fu2["verdict_reason"]
    # the mounting was already corrected: the frame now predicts the fragment
    assert fu2["correction"]["residual_mm"] < 1e-6
    rows2 = fu2["prescription"]["rows"]
    hist2 = [r for r in rows2 if r["phase"] == "history"]
    assert [h["day"] for h in hist2] == [r["day"] for r in rows if r["day"] <= second_day]
    corr2 = [r for r in rows2 if r["phase"] == "correction"]
    assert corr2[0]["day"] == second_day + 1
    assert fu2["prescription"]["last_day"] == corr2[-1]["day"]


def test_a_follow_up_block_is_only_the_record_of_a_real_follow_up(setup: Setup) -> None:
    """A follow_up block names the plan a version was followed up from: a new case cannot
    carry one, an edit keeps it only while it names a plan of the case and the version that
    plan was made from (it was accepted naming any plan, or none that exists)."""
    c = setup.client
    got = c.get(f"{API}/cases/{setup.case_id}", params={"version": 2})
    if got.status_code == 404:  # run alone: make the follow-up version first
        r = c.post(f"{API}/plans/{setup.plan_id}/follow-ups", json=setup.body())
        assert r.status_code == 202, r.text
        assert setup.recorder.run() == ["done"]
        got = c.get(f"{API}/cases/{setup.case_id}", params={"version": 2})
    v2 = got.json()["case"]
    assert v2["follow_up"]["previous_plan_id"] == setup.plan_id
    count = c.get(f"{API}/cases").json()["count"]
    p = _problem(c.post(f"{API}/cases", json=v2))
    assert p["field"] == "follow_up" and p["limit"] == "absent"
    assert setup.plan_id in p["value"]
    assert c.get(f"{API}/cases").json()["count"] == count  # nothing stored
    current = c.get(f"{API}/cases/{setup.case_id}").json()["version"]
    forged = {**v2, "follow_up": {**v2["follow_up"], "previous_plan_id": "no-such-plan"}}
    p = _problem(c.put(f"{API}/cases/{setup.case_id}", json=forged))
    assert (p["field"], p["value"]) == ("follow_up.previous_plan_id", "no-such-plan")
    wrong = {**v2, "follow_up": {**v2["follow_up"], "previous_case_version": 7}}
    p = _problem(c.put(f"{API}/cases/{setup.case_id}", json=wrong))
    assert (p["field"], p["value"], p["limit"]) == ("follow_up.previous_case_version", 7, 1)
    assert c.get(f"{API}/cases/{setup.case_id}").json()["version"] == current
    # another case cannot claim this case's plan
    other = c.post(f"{API}/cases", json=paper_case()).json()["id"]
    p = _problem(c.put(f"{API}/cases/{other}", json=v2))
    assert p["field"] == "follow_up.previous_plan_id" and other in p["limit"]
    # an edit of the follow-up version that keeps its true record is stored
    edited = {**v2, "description": "edited after the follow-up"}
    r = c.put(f"{API}/cases/{setup.case_id}", json=edited)
    assert r.status_code == 200, r.text
    assert r.json()["version"] == current + 1
    assert r.json()["case"]["follow_up"] == v2["follow_up"]
    # without the block it is an ordinary version
    plain = {k: v for k, v in v2.items() if k != "follow_up"}
    assert c.post(f"{API}/cases", json=plain).status_code == 201


def test_follow_up_routes_need_the_token(tmp_path: Path) -> None:
    client, _ = make_client(tmp_path, api_tokens=TOKEN)
    good = {"Authorization": f"Bearer {TOKEN}"}
    with client:
        for path in ("/follow-ups/x", "/follow-ups/x/prescription", "/plans/x/follow-ups"):
            assert client.get(API + path).status_code == 401
            assert client.get(API + path, headers=good).status_code == 404
        assert client.post(f"{API}/plans/x/follow-ups", json={}).status_code == 401
