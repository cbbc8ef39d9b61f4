// Schedules: the robot trajectory summary, the fixator prescription table, CSV, print view.

import { num, verdictText } from "./results.js";
import { trackTable } from "./clinical.js";

function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

/** The colours of struts 1-6: the schedule's own (``strut_colours`` / ``strut_colors``) if it
 * carries them, else none (a prescription never shows colours the frame does not have). */
export function strutColours(schedule) {
  const c = schedule.strut_colours || schedule.strut_colors;
  return Array.isArray(c) && c.length === 6 ? c : null;
}

/** A session's flags: the row's own ``flags`` when it carries them (start, hold, swaps,
 * range flags), else derived as the CSV does (start, hold, the schedule's strut flags). */
export function rowFlags(schedule, row) {
  if (Array.isArray(row.flags)) {
    return row.flags.map((f) => (typeof f === "string" ? f : f.message || JSON.stringify(f)));
  }
  const out = [];
  if (row.day === 0) out.push("start");
  else if (row.held) out.push("hold");
  for (const f of schedule.flags || []) {
    const session = f.adjustment ?? f.session;
    if (f.day === row.day && session === row.session) out.push(`strut${f.strut}:${f.kind}`);
  }
  return out;
}

function strutHeader(i, colours) {
  const th = el("th", { scope: "col" });
  if (colours) {
    const sw = el("span", { class: "swatch", "aria-hidden": "true" });
    if (CSS.supports("color", colours[i])) sw.style.background = colours[i];
    th.appendChild(sw);
  }
  th.appendChild(document.createTextNode(`strut ${i + 1}${colours ? ` (${colours[i]})` : ""}, mm`));
  return th;
}

/** The prescription table (day, date, session, order, readings, clearance, travel, flags). */
export function fixatorTable(schedule, table) {
  table.replaceChildren();
  const colours = strutColours(schedule);
  const rows = schedule.rows || [];
  const hasDate = rows.some((r) => r.date);
  // readings to the strut scale's resolution (0.5 mm -> one decimal); as mounted: two at least
  const g = Number(schedule.graduation_mm) || 0;
  const decimals = g > 0 ? Math.min(4, Math.max(1, String(g).split(".")[1]?.length || 0)) : 4;
  table.appendChild(el("caption", {}, `Prescription: ${schedule.total_days} days, ${schedule.total_sessions} sessions; ` +
    "turn the struts one at a time in the order given, each to its reading."));
  const head = el("tr");
  head.appendChild(el("th", { scope: "col" }, "day"));
  if (hasDate) head.appendChild(el("th", { scope: "col" }, "date"));
  const hasPhase = rows.some((r) => r.phase);
  if (hasPhase) head.appendChild(el("th", { scope: "col" }, "phase"));
  head.append(el("th", { scope: "col" }, "session"), el("th", { scope: "col" }, "strut order"));
  for (let i = 0; i < 6; i++) head.appendChild(strutHeader(i, colours));
  const hasSizes = rows.some((r) => Array.isArray(r.strut_sizes) && r.strut_sizes.length);
  const hasLimit = rows.some((r) => r.limit);
  if (hasSizes) head.appendChild(el("th", { scope: "col" }, "strut sizes"));
  head.append(el("th", { scope: "col" }, "worst clearance, mm"), el("th", { scope: "col" }, "travel, mm"));
  if (hasLimit) head.appendChild(el("th", { scope: "col" }, "pace set by"));
  head.appendChild(el("th", { scope: "col" }, "flags"));
  const thead = el("thead");
  thead.appendChild(head);
  const tbody = el("tbody");
  for (const r of rows) {
    const tr = el("tr");
    const flags = rowFlags(schedule, r);
    if (flags.some((f) => f !== "start" && f !== "hold" && !f.startsWith("swap"))) tr.className = "flagged";
    tr.appendChild(el("th", { scope: "row" }, String(r.day)));
    if (hasDate) tr.appendChild(el("td", {}, r.date || ""));
    if (hasPhase) tr.appendChild(el("td", {}, r.phase ? `${r.phase}${r.prescription_day !== undefined && r.prescription_day !== null ? ` (day ${r.prescription_day})` : ""}` : ""));
    tr.append(el("td", { class: "num" }, String(r.session)), el("td", { class: "order" }, r.order || (r.day === 0 ? "as mounted" : "—")));
    const moved = new Set((r.moves || []).map((m) => m.strut));
    (r.readings_mm || []).forEach((v, i) => {
      const cls = `num${moved.has(i + 1) ? " moved" : ""}`;
      tr.appendChild(el("td", { class: cls }, v.toFixed(r.day === 0 ? Math.max(2, decimals) : decimals)));
    });
    if (hasSizes) tr.appendChild(el("td", {}, (r.strut_sizes || []).join(" / ")));
    tr.append(
      el("td", { class: "num" }, r.worst_clearance_mm === null || r.worst_clearance_mm === undefined ? "" : num(r.worst_clearance_mm, 3)),
      el("td", { class: "num" }, r.travel_mm === undefined ? "" : num(r.travel_mm, 3)),
    );
    if (hasLimit) tr.appendChild(el("td", {}, r.limit || ""));
    tr.appendChild(el("td", {}, flags.join("; ")));
    tbody.appendChild(tr);
  }
  table.append(thead, tbody);
}

/** The robot time series, thinned to about one row a second (the CSV has every sample). */
export function robotTable(schedule, table) {
  table.replaceChildren();
  const t = schedule.t_s || [];
  const every = Math.max(1, Math.round(schedule.sample_rate_hz || 1));
  table.appendChild(el("caption", {}, `Robot rod lengths, every ${every === 1 ? "" : `${every}th `}sample of ${t.length} ` +
    `(${num(schedule.sample_rate_hz, 2)} Hz); the CSV has all of them.`));
  const head = el("tr");
  head.appendChild(el("th", { scope: "col" }, "t, s"));
  for (let i = 0; i < 6; i++) head.appendChild(strutHeader(i, null));
  const thead = el("thead");
  thead.appendChild(head);
  const tbody = el("tbody");
  for (let k = 0; k < t.length; k++) {
    if (k % every !== 0 && k !== t.length - 1) continue;
    const tr = el("tr");
    tr.appendChild(el("th", { scope: "row" }, num(t[k], 2)));
    for (const v of schedule.rod_lengths_mm[k]) tr.appendChild(el("td", { class: "num" }, v.toFixed(3)));
    tbody.appendChild(tr);
  }
  table.append(thead, tbody);
}

export function scheduleSummary(plan) {
  const s = plan.schedule;
  const box = document.getElementById("schedule-summary");
  box.replaceChildren();
  const dl = el("dl", { class: "summary" });
  const add = (k, v) => {
    const w = el("div");
    w.append(el("dt", {}, k), el("dd", {}, v));
    dl.appendChild(w);
  };
  if (s.kind === "robot") {
    const traj = plan.trajectory || {};
    add("kind", "robot: timed rod lengths");
    add("duration", `${num(s.duration_s, 2)} s, ${s.n_samples} samples at ${num(s.sample_rate_hz, 2)} Hz`);
    add("velocity limit", `${num(traj.v_max_mm_s, 3)} mm/s (max used ${num(Math.max(...(traj.max_abs_velocity_mm_s || [0])), 3)})`);
    add("acceleration limit", `${num(traj.a_max_mm_s2, 3)} mm/s² (max used ${num(Math.max(...(traj.max_abs_acceleration_mm_s2 || [0])), 3)})`);
  } else {
    add("kind", "fixator: day-by-day prescription");
    add("duration", `${s.total_days} days, ${s.adjustments_per_day} session(s) a day, ${s.held_sessions} held`);
    add("rate", `${num(s.rate_mm_per_day, 3)} mm/day (max day travel ${num(s.max_day_travel_mm, 3)} mm), ${num(s.rotation_rate_deg_per_day, 3)}°/day`);
    add("strut graduation", `${num(s.graduation_mm, 3)} mm`);
    add("worst clearance", `${num(s.worst_clearance_mm, 3)} mm over every single-strut move`);
    add("final error", `${num(s.final_position_error_mm, 3)} mm, ${num(s.final_rotation_error_deg, 3)}°${s.final_error_flagged ? " (FLAGGED)" : ""}`);
    if (s.final_readings_note) add("final readings", String(s.final_readings_note));
    if (s.duration_set_by) add("duration set by", String(s.duration_set_by));
    if (s.start_date) add("dates", `${s.start_date} (mounting, day 0) to ${s.end_date || "—"}`);
  }
  box.appendChild(dl);
}

/** A file download of ``text`` (a blob URL: the CSV came through the API with its headers). */
export function download(text, filename, type = "text/csv") {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = el("a", { href: url, download: filename });
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

/** The print view: reads as a prescription (case, date, robot, rows, certificate verdict). */
export function renderPrintView(plan, caseRecord, extra = []) {
  const view = document.getElementById("print-view");
  view.replaceChildren();
  const s = plan.schedule;
  const c = caseRecord.case;
  const fixator = s && s.kind === "fixator";
  view.appendChild(el("h1", {}, fixator ? "Strut adjustment prescription" : "Robot motion schedule"));
  const v = verdictText(plan);
  view.appendChild(el("p", { class: `print-verdict ${v.ok ? "ok" : "bad"}` }, `Certificate verdict: ${v.text}`));
  const dl = el("dl", { class: "print-meta" });
  const add = (k, val) => {
    const w = el("div");
    w.append(el("dt", {}, k), el("dd", {}, val));
    dl.appendChild(w);
  };
  const r = c.robot || {};
  add("Case", `${c.name} (case ${caseRecord.id}, version ${caseRecord.version})`);
  if (c.description) add("Description", c.description);
  add("Date printed", new Date().toISOString().slice(0, 10));
  add("Plan", `${plan.id}, ${plan.planner} seed ${plan.seed}, hexaplan ${plan.software_version}`);
  add("Robot", `base ring radius ${r.base_radius_mm} mm, moving ring radius ${r.platform_radius_mm} mm, ` +
    `struts ${r.rod_length_min_mm}–${r.rod_length_max_mm} mm, hinges ≤ ${r.hinge_angle_max_deg}°`);
  add("Start pose", `${c.start.position_mm.join(", ")} mm; ZYX ${c.start.euler_deg.join(", ")}°`);
  add("Goal pose", `${c.goal.position_mm.join(", ")} mm; ZYX ${c.goal.euler_deg.join(", ")}°`);
  if (fixator) {
    add("Schedule", `${s.total_days} days, ${s.adjustments_per_day} session(s) a day, ` +
      `${num(s.rate_mm_per_day, 3)} mm/day, strut graduation ${num(s.graduation_mm, 3)} mm`);
    if (s.start_date) add("Dates", `day 0 (readings as mounted) ${s.start_date}, last day ${s.end_date || "—"}`);
    if (s.duration_set_by) add("Pace set by", String(s.duration_set_by));
    if (s.final_readings_note) add("Final readings", String(s.final_readings_note));
    for (const [k, val] of extra) add(k, val);
    add("Instructions", "Each session, turn the struts one at a time in the order given, each to its reading. " +
      "Day 0 gives the readings as mounted.");
  } else if (s) {
    add("Schedule", `${num(s.duration_s, 2)} s, ${s.n_samples} samples at ${num(s.sample_rate_hz, 2)} Hz`);
  }
  view.appendChild(dl);
  const table = el("table", { class: "data print-table" });
  if (fixator) fixatorTable(s, table);
  else if (s) robotTable(s, table);
  view.appendChild(table);
  if (plan.deformity_track && plan.deformity_track.kind) {
    const track = el("table", { class: "data print-table print-track" });
    trackTable(plan.deformity_track, track);
    view.appendChild(track);
  }
  view.appendChild(el("p", { class: "signature" }, "Checked and approved by: ______________________   Date: ____________"));
}
