// The case page: enter a case, plan it, read the certified result, print the prescription.

import * as api from "./api.js";
import {
  addObstacle, clearErrors, fillCase, fillRobotDefaults, readCase, showProblems, showRanges, syncToggles,
} from "./form.js";
import { renderCertificate, renderRodPlot, renderSummary } from "./results.js";
import { download, fixatorTable, renderPrintView, robotTable, scheduleSummary } from "./schedule.js";
import { setupMeshes } from "./meshes.js";
import { loadScene } from "./scene.js";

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
  const record = state.caseRecord && state.caseRecord.case.name === body.name
    ? await api.put(`cases/${state.caseRecord.id}`, body)
    : await api.post("cases", body);
  state.caseRecord = record;
  state.savedJson = text;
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
    const first = showProblems(err.problems, { root, title, summaryId });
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
  $("print-button").addEventListener("click", () => window.print());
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

init();
