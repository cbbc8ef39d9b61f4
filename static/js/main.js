// The case page: enter a case, plan it, read the certified result, print the prescription.

import * as api from "./api.js";
import {
  addObstacle, clearErrors, fillCase, fillRobotDefaults, readCase, showProblems, showRanges, syncToggles,
} from "./form.js";
import { num, renderCertificate, renderRodPlot, renderSummary } from "./results.js";
import { download, fixatorTable, renderPrintView, robotTable, scheduleSummary } from "./schedule.js";
import { setupMeshes } from "./meshes.js";
import { loadScene } from "./scene.js";
import { entryMode, renderMountingCheck, renderTrack, setupClinical, showDerived } from "./clinical.js";

const $ = (id) => document.getElementById(id);
const POLL_MS = 400;

const state = {
  openapi: null,
  caseRecord: null, // {id, version, case} as the API stored it
  savedJson: null, // the form's JSON that caseRecord was made from
  plan: null,
};

function status(text, busy = false) {
  $("plan-status").textContent = text;
  $("plan-button").disabled = busy;
  $("plan-button").setAttribute("aria-busy", busy ? "true" : "false");
}

async function loadPaperCase() {
  const data = await api.get("/static/examples/paper_case.json");
  fillCase(data);
  applyRanges();
  status("Paper case loaded: check it, then plan.");
}

function applyRanges() {
  if (!state.openapi) return;
  const root = { $ref: "#/components/schemas/CaseSpec" };
  showRanges(state.openapi, root, $("case-form"));
  showRanges(state.openapi, root, $("fs-robot"), true);
}

/** Store the form's case (new case, or a new version when it changed since the last plan). */
async function saveCase() {
  const body = readCase();
  const text = JSON.stringify(body);
  if (state.caseRecord && text === state.savedJson) return state.caseRecord;
  // a follow-up's record belongs to its case: a new case (renamed) is not a follow-up
  const { follow_up: _record, ...fresh } = body;
  const record = state.caseRecord && state.caseRecord.case.name === body.name
    ? await api.put(`cases/${state.caseRecord.id}`, body)
    : await api.post("cases", fresh);
  state.caseRecord = record;
  state.savedJson = text;
  showDerived(record);
  return record;
}

function readOptions() {
  const schedule = $("opt-schedule").value || null;
  const numberOr = (input) => {
    const t = input.value.trim();
    const n = Number(t);
    return t !== "" && Number.isFinite(n) ? n : t;
  };
  const options = {
    planner: $("opt-planner").value,
    seed: numberOr($("opt-seed")),
    orientation: $("opt-orientation").value,
    schedule,
    smooth: schedule !== null,
  };
  if (schedule === "fixator") {
    options.rate_mm_per_day = numberOr($("opt-rate"));
    options.adjustments_per_day = numberOr($("opt-sessions"));
    options.graduation_mm = numberOr($("opt-graduation"));
  }
  return options;
}

async function plan(event) {
  event.preventDefault();
  clearErrors();
  $("result").hidden = true;
  $("schedule").hidden = true;
  status("Checking the case…", true);
  let record;
  try {
    record = await saveCase();
  } catch (err) {
    return refused(err, $("case-form"), "The server refused the case");
  }
  status(`Case ${record.id} v${record.version} stored; starting the plan…`, true);
  let accepted;
  try {
    accepted = await api.post(`cases/${record.id}/plans`, readOptions());
  } catch (err) {
    return refused(err, $("plan-form"), "The server refused the plan options", "plan-error-summary");
  }
  await follow(accepted.id);
}

function refused(err, root, title, summaryId = "error-summary") {
  if (err instanceof api.ApiError && err.problems.length) {
    // a clinical entry's derived start, goal and workspace are named at the entry
    const aliases = entryMode() === "clinical" ? { start: "clinical", goal: "clinical", workspace: "clinical" } : {};
    const first = showProblems(err.problems, { root, title, summaryId, aliases });
    status(`${title}: see the messages at the fields.`);
    if (first) first.focus();
  } else {
    status(`Error: ${err.message}`);
  }
}

async function follow(planId) {
  const bar = $("plan-progress");
  bar.hidden = false;
  bar.value = 0;
  for (;;) {
    let plan;
    try {
      plan = await api.get(`plans/${planId}`);
    } catch (err) {
      bar.hidden = true;
      return status(`Error while following plan ${planId}: ${err.message}`);
    }
    const job = plan.job;
    bar.value = job.progress;
    if (job.state === "done") {
      bar.hidden = true;
      status(`Plan ${planId} done.`);
      return showPlan(plan);
    }
    if (job.state === "failed") {
      bar.hidden = true;
      return status(`Plan ${planId} failed: ${job.error}`);
    }
    status(`Plan ${planId}: ${job.state}, ${Math.round(job.progress * 100)} %`, true);
    await api.sleep(POLL_MS);
  }
}

function showPlan(plan) {
  state.plan = plan;
  renderSummary(plan);
  renderCertificate(plan);
  renderRodPlot(plan, state.caseRecord.case.robot);
  renderMountingCheck(plan);
  renderTrack(plan);
  $("result").hidden = false;
  $("result").dataset.caseId = state.caseRecord.id;
  $("result").dataset.planId = plan.id;
  const s = plan.schedule;
  if (s && s.usable) {
    scheduleSummary(plan);
    if (s.kind === "fixator") fixatorTable(s, $("schedule-table"));
    else robotTable(s, $("schedule-table"));
    renderPrintView(plan, state.caseRecord);
    $("schedule").hidden = false;
  } else if (plan.options && plan.options.schedule) {
    $("schedule-summary").textContent = `No usable schedule: ${plan.verdict_reason || (s && s.reason) || plan.status}`;
    $("schedule-table").replaceChildren();
    $("schedule").hidden = false;
  }
  $("followup").hidden = !(s && s.usable && s.kind === "fixator");
  $("fu-result").hidden = true;
  state.prescriptionRows = s && s.rows ? s.rows : [];
  $("download-csv").disabled = !(s && s.usable);
  $("print-button").disabled = !(s && s.usable);
  $("verdict").focus();
  loadScene(true, state.hasScene);
}

async function downloadCsv() {
  const plan = state.plan;
  try {
    const { text } = await api.getText(`plans/${plan.id}/schedule?format=csv`);
    download(text, `schedule-${plan.id}.csv`);
  } catch (err) {
    status(`CSV download refused: ${err.message}`);
  }
}

async function loadRobotDefaults() {
  try {
    const robot = await api.get("robot/default");
    fillRobotDefaults(robot.robot);
  } catch (err) {
    status(`Could not read the default robot: ${err.message}` +
      (err.status === 401 ? " (give the server's token under Server access)" : ""));
  }
}

async function init() {
  const token = $("api-token");
  token.value = api.getToken();
  token.addEventListener("change", () => {
    api.setToken(token.value.trim());
    loadRobotDefaults(); // what a missing token may have refused at load
  });
  $("load-paper").addEventListener("click", () => loadPaperCase().catch((e) => status(`Error: ${e.message}`)));
  $("clear-errors").addEventListener("click", () => clearErrors());
  $("add-obstacle").addEventListener("click", () => {
    const li = addObstacle();
    applyRanges();
    li.querySelector("input").focus();
  });
  $("bone-on").addEventListener("change", syncToggles);
  $("fragment-on").addEventListener("change", syncToggles);
  $("plan-form").addEventListener("submit", plan);
  $("download-csv").addEventListener("click", downloadCsv);
  $("print-button").addEventListener("click", () => {
    renderPrintView(state.plan, state.caseRecord);
    window.print();
  });
  setupClinical(applyRanges);
  $("followup-form").addEventListener("submit", followUp);
  $("fu-fill").addEventListener("click", fillFollowUp);
  $("fu-print").addEventListener("click", () => {
    renderPrintView(state.followUp.printPlan, state.followUp.caseRecord, state.followUp.extra);
    window.print();
  });
  const syncFixator = () => { $("fixator-options").hidden = $("opt-schedule").value !== "fixator"; };
  $("opt-schedule").addEventListener("change", syncFixator);
  syncFixator();
  setupMeshes(status);
  try {
    state.openapi = await api.get("/openapi.json");
  } catch {
    state.openapi = null; // ranges are a hint; the server validates regardless
  }
  // what this server offers, from its own API description: no request to a missing route
  const paths = (state.openapi && state.openapi.paths) || {};
  state.hasScene = !state.openapi || "/api/v1/scene" in paths;
  state.hasMeshes = !state.openapi || "/api/v1/meshes" in paths;
  document.querySelectorAll("[data-mesh-target]").forEach((box) => { box.hidden = !state.hasMeshes; });
  loadScene(false, state.hasScene);
  await loadRobotDefaults();
  applyRanges();
  document.body.dataset.ready = "true";
}

// --- follow-up: residual correction ----------------------------------------------------------

/** The follow-up form's readings and pose from the shown prescription's row of that day. */
function fillFollowUp() {
  const day = Number($("fu-day").value);
  const rows = (state.prescriptionRows || []).filter((r) => r.day <= day);
  const row = rows[rows.length - 1];
  if (!row) return;
  row.readings_mm.forEach((v, i) => { $("followup-form").querySelector(`[data-field="strut_readings_mm[${i}]"]`).value = String(v); });
  for (const key of ["position_mm", "euler_deg"]) {
    if (!Array.isArray(row[key])) continue;
    row[key].forEach((v, i) => {
      $("followup-form").querySelector(`[data-field="measured_pose.${key}[${i}]"]`).value = String(Math.round(v * 1000) / 1000);
    });
  }
}

function readFollowUp() {
  const body = { strut_readings_mm: [], measured_pose: { position_mm: [], euler_deg: [] } };
  for (const input of $("followup-form").querySelectorAll("input[data-field]")) {
    const t = input.value.trim().replace(",", ".");
    const n = Number(t);
    const value = t === "" ? null : Number.isFinite(n) ? n : input.value;
    const m = input.dataset.field.match(/^(.*)\[(\d+)\]$/);
    if (!m) { body[input.dataset.field] = value; continue; }
    const parts = m[1].split(".");
    let target = body;
    for (const p of parts) target = target[p];
    target[Number(m[2])] = value;
  }
  return body;
}

function fuStatus(text, busy = false) {
  $("fu-status").textContent = text;
  $("fu-button").disabled = busy;
  $("fu-button").setAttribute("aria-busy", busy ? "true" : "false");
}

async function followUp(event) {
  event.preventDefault();
  clearErrors($("followup"));
  $("fu-error-summary").hidden = true;
  $("fu-result").hidden = true;
  fuStatus("Checking the follow-up…", true);
  let accepted;
  try {
    accepted = await api.post(`plans/${state.plan.id}/follow-ups`, readFollowUp());
  } catch (err) {
    fuStatus("");
    if (err instanceof api.ApiError && err.problems.length) {
      const first = showProblems(err.problems, {
        root: $("followup-form"), title: "The server refused the follow-up", summaryId: "fu-error-summary",
      });
      fuStatus("The server refused the follow-up: see the messages at the fields.");
      if (first) first.focus();
    } else {
      fuStatus(`Error: ${err.message}`);
    }
    return;
  }
  let fu;
  for (;;) {
    try {
      fu = await api.get(`follow-ups/${accepted.id}`);
    } catch (err) {
      return fuStatus(`Error while following follow-up ${accepted.id}: ${err.message}`);
    }
    if (fu.job.state === "done") break;
    if (fu.job.state === "failed") return fuStatus(`Follow-up ${accepted.id} failed: ${fu.job.error}`);
    fuStatus(`Follow-up ${accepted.id}: re-planning, ${fu.job.state}, ${Math.round(fu.job.progress * 100)} %`, true);
    await api.sleep(POLL_MS);
  }
  fuStatus(`Follow-up ${accepted.id} done (case ${fu.case_id} v${fu.case_version}).`);
  await showFollowUp(fu);
}

async function showFollowUp(fu) {
  const replan = await api.get(fu.plan_url);
  const stored = await api.get(`cases/${fu.case_id}`);
  const caseRecord = { id: fu.case_id, version: fu.case_version, case: stored.case };
  const verdict = $("fu-verdict");
  const ok = fu.verdict === "certified" || fu.ok === true;
  verdict.textContent = ok ? "CERTIFIED: the re-planned motion passed every condition of the independent check"
    : `NOT CERTIFIED: ${fu.verdict_reason || fu.verdict || "no usable prescription"}`;
  verdict.className = `verdict ${ok ? "ok" : "bad"}`;
  const dl = $("fu-summary");
  dl.replaceChildren();
  const add = (k, v) => {
    const w = document.createElement("div");
    const dt = document.createElement("dt");
    const dd = document.createElement("dd");
    dt.textContent = k;
    dd.textContent = v;
    w.append(dt, dd);
    dl.appendChild(w);
  };
  const c = fu.correction || {};
  const rx = fu.prescription;
  add("follow-up", `day ${fu.day} of plan ${fu.previous_plan.id}; re-plan ${replan.id}`);
  if (c.residual_mm !== undefined) add("residual (measured vs expected)", `${num(c.residual_mm, 3)} mm, ${num(c.residual_deg, 3)}°`);
  table: {
    const table = $("fu-table");
    table.replaceChildren();
    if (!rx) {
      add("prescription", "none usable");
      break table;
    }
    add("continued prescription", `days ${rx.first_day}–${rx.last_day} (${rx.correction_days} correction days after day ${fu.day})`);
    const schedule = { ...(replan.schedule || {}), rows: rx.rows, total_days: rx.last_day, total_sessions: rx.rows.length };
    fixatorTable(schedule, table);
    const extra = [["Follow-up", `day ${fu.day} of plan ${fu.previous_plan.id}: rows to day ${fu.day} as prescribed (history), ` +
      `the readings entered at the follow-up, then the re-planned correction (days ${fu.day + 1}–${rx.last_day})`]];
    state.followUp = { printPlan: { ...replan, schedule }, caseRecord, extra };
    renderPrintView(state.followUp.printPlan, caseRecord, extra);
  }
  $("fu-print").disabled = !rx;
  // the next follow-up continues from this one
  state.plan = replan;
  state.caseRecord = caseRecord;
  state.savedJson = null;
  state.prescriptionRows = rx ? rx.rows : [];
  $("fu-result").hidden = false;
  verdict.focus();
}

init();
