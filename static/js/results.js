// The plan's result: verdict, figures, certificate margins, rod-length plot.

export const STRUT_COLOURS = ["#c62828", "#ef6c00", "#f9a825", "#2e7d32", "#1565c0", "#6a1b9a"];

export function num(x, digits = 3) {
  if (x === null || x === undefined) return "—";
  if (typeof x !== "number") return String(x);
  if (x !== 0 && Math.abs(x) < 10 ** -digits) return x.toExponential(1);
  const text = x.toFixed(digits);
  return text.includes(".") ? text.replace(/\.?0+$/, "") : text;
}

function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

/** One line: CERTIFIED, or NOT CERTIFIED and why (the CLI's verdict line). */
export function verdictText(plan) {
  const cert = plan.certificate;
  if (plan.verdict === "certified" || (cert && cert.passed && plan.status === "exact")) {
    return { ok: true, text: "CERTIFIED: the timed motion passed every condition of the independent check" };
  }
  if (!cert && plan.status === "exact" && !plan.options?.smooth && !plan.options?.schedule) {
    return { ok: null, text: `PATH FOUND (${plan.status}), not certified: no motion was asked for (choose a schedule)` };
  }
  const why = plan.verdict_reason || plan.reason || plan.status || "unknown";
  return { ok: false, text: `NOT CERTIFIED: ${why}` };
}

export function renderSummary(plan) {
  const verdict = document.getElementById("verdict");
  const v = verdictText(plan);
  verdict.textContent = v.text;
  verdict.className = `verdict ${v.ok === true ? "ok" : v.ok === false ? "bad" : "neutral"}`;
  const traj = plan.trajectory || {};
  const rows = [
    ["status", `${plan.status}${plan.reason ? ` — ${plan.reason}` : ""}`],
    ["planner, seed", `${plan.planner}, seed ${plan.seed}${plan.requested_seed !== undefined && plan.requested_seed !== plan.seed ? ` (asked ${plan.requested_seed})` : ""}`],
    ["path length", `${num(plan.path_length_mm, 3)} mm (translation), rotation ${num(plan.rotation_deg, 2)}°`],
    ["nodes (path / total)", `${plan.path_nodes} / ${plan.total_nodes}`],
    ["node utilization", `${num(plan.node_utilization_pct, 2)} %`],
    ["planning time", `${num(plan.time_s, 3)} s`],
    ["execution buffer", plan.clearance_buffer_mm !== undefined ? `${num(plan.clearance_buffer_mm, 3)} mm` : "—"],
    ["attempts", plan.attempts ? `${plan.attempts.length} (${plan.attempts.map((a) => a.step).join(", ")})` : "—"],
  ];
  if (traj.duration_s !== undefined) {
    rows.push(["motion duration", `${num(traj.duration_s, 2)} s (${traj.fit} fit)`]);
    rows.push([
      "FK deviation",
      `max ${num(traj.fk_max_deviation_mm, 4)} mm / ${num(traj.fk_max_deviation_deg, 4)}°, ` +
        `RMS ${num(traj.fk_rms_deviation_mm, 4)} mm / ${num(traj.fk_rms_deviation_deg, 4)}°`,
    ]);
  }
  const dl = document.getElementById("summary");
  dl.replaceChildren();
  for (const [k, value] of rows) {
    const wrap = el("div");
    wrap.append(el("dt", {}, k), el("dd", {}, value));
    dl.appendChild(wrap);
  }
}

const CONDITION_LABELS = {
  rod_length: "rod length to its limits",
  hinge_angle: "hinge angle to its limit",
  obstacle_clearance: "clearance to keep-out spheres",
  bone_clearance: "clearance to the bone",
  workspace: "inside the workspace",
  rod_rod_gap: "gap between rods",
  rod_obstacle_clearance: "rods to obstacles",
  ring_clearance: "rings to obstacles",
  condition_number: "Jacobian condition number (≤ limit)",
  rod_velocity: "rod velocity to v max",
  rod_acceleration: "rod acceleration to a max",
  end_velocity: "at rest at the end (velocity)",
  end_acceleration: "at rest at the end (acceleration)",
  fk_convergence: "forward kinematics converged",
  fk_position_deviation: "FK position deviation to tolerance",
  fk_rotation_deviation: "FK rotation deviation to tolerance",
  endpoint_position: "end poses (position)",
  endpoint_rotation: "end poses (rotation)",
};

export function renderCertificate(plan) {
  const table = document.getElementById("certificate");
  table.replaceChildren();
  const cert = plan.certificate;
  if (!cert) {
    table.appendChild(el("caption", {}, "No certificate: the plan has no timed motion."));
    return;
  }
  table.appendChild(el("caption", {}, cert.passed
    ? `Passed: ${cert.conditions.length} conditions, ${cert.n_samples} samples`
    : `Failed: ${cert.failed.join(", ")}`));
  const head = el("tr");
  for (const h of ["condition", "result", "worst margin", "where", "when"]) head.appendChild(el("th", { scope: "col" }, h));
  const thead = el("thead");
  thead.appendChild(head);
  const tbody = el("tbody");
  // violated first, then the tightest margins
  const conditions = [...cert.conditions].sort((a, b) => (a.passed === b.passed ? 0 : a.passed ? 1 : -1));
  for (const c of conditions) {
    const tr = el("tr", { class: c.passed ? "" : "failed", "data-condition": c.name });
    tr.appendChild(el("th", { scope: "row" }, CONDITION_LABELS[c.name] || c.name));
    tr.appendChild(el("td", {}, c.passed ? "pass" : "FAIL"));
    tr.appendChild(el("td", { class: "num" }, c.worst_margin === null ? "nothing to check" : `${num(c.worst_margin, 4)} ${c.unit === "1" ? "" : c.unit}`));
    tr.appendChild(el("td", {}, c.detail || ""));
    tr.appendChild(el("td", { class: "num" }, c.worst_margin === null ? "" : `t = ${num(c.at_t_s, 2)} s`));
    tbody.appendChild(tr);
  }
  table.append(thead, tbody);
}

/** Rod lengths against time (SVG drawn here), with the rod limits as dashed lines. */
export function renderRodPlot(plan, robot) {
  const box = document.getElementById("rod-plot");
  box.replaceChildren();
  const traj = plan.trajectory;
  if (!traj || !traj.t_s || !traj.t_s.length) {
    box.appendChild(el("p", { class: "hint" }, "No timed motion to plot."));
    return;
  }
  const W = 640, H = 300, L = 58, R = 12, T = 12, B = 40;
  const t = traj.t_s, rods = traj.rod_lengths_mm;
  const lo = robot?.rod_length_min_mm, hi = robot?.rod_length_max_mm;
  let ymin = Math.min(...rods.flat()), ymax = Math.max(...rods.flat());
  const pad = Math.max(5, (ymax - ymin) * 0.08);
  ymin -= pad; ymax += pad;
  const tmax = t[t.length - 1] || 1;
  const x = (v) => L + (v / tmax) * (W - L - R);
  const y = (v) => T + (1 - (v - ymin) / (ymax - ymin)) * (H - T - B);
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  svg.setAttribute("role", "img");
  svg.setAttribute("aria-labelledby", "rod-plot-title");
  const title = document.createElementNS(ns, "title");
  title.id = "rod-plot-title";
  const first = rods[0], last = rods[rods.length - 1];
  title.textContent = `Rod lengths over ${num(tmax, 1)} s: ` +
    first.map((v, i) => `rod ${i + 1} ${num(v, 1)} to ${num(last[i], 1)} mm`).join("; ");
  svg.appendChild(title);
  const line = (x1, y1, x2, y2, cls) => {
    const l = document.createElementNS(ns, "line");
    Object.entries({ x1, y1, x2, y2, class: cls }).forEach(([k, v]) => l.setAttribute(k, v));
    svg.appendChild(l);
  };
  const text = (tx, ty, s, anchor = "end", cls = "tick") => {
    const e = document.createElementNS(ns, "text");
    e.setAttribute("x", tx); e.setAttribute("y", ty); e.setAttribute("text-anchor", anchor);
    e.setAttribute("class", cls); e.textContent = s;
    svg.appendChild(e);
  };
  line(L, T, L, H - B, "axis");
  line(L, H - B, W - R, H - B, "axis");
  const step = niceStep((ymax - ymin) / 5);
  for (let v = Math.ceil(ymin / step) * step; v <= ymax; v += step) {
    line(L, y(v), W - R, y(v), "grid");
    text(L - 6, y(v) + 4, num(v, 0));
  }
  const tstep = niceStep(tmax / 6);
  for (let v = 0; v <= tmax + 1e-9; v += tstep) text(x(v), H - B + 16, num(v, 1), "middle");
  text(W / 2, H - 6, "time, s", "middle", "label");
  text(14, T + (H - T - B) / 2, "rod length, mm", "middle", "label vertical");
  for (const [limit, name] of [[lo, "min"], [hi, "max"]]) {
    if (typeof limit === "number" && limit >= ymin && limit <= ymax) {
      line(L, y(limit), W - R, y(limit), "limit");
      text(W - R - 4, y(limit) - 4, `rod ${name} ${limit} mm`, "end", "tick");
    }
  }
  const stride = Math.max(1, Math.floor(t.length / 600));
  for (let r = 0; r < 6; r++) {
    const pts = [];
    for (let i = 0; i < t.length; i += stride) pts.push(`${x(t[i]).toFixed(1)},${y(rods[i][r]).toFixed(1)}`);
    pts.push(`${x(t[t.length - 1]).toFixed(1)},${y(rods[t.length - 1][r]).toFixed(1)}`);
    const pl = document.createElementNS(ns, "polyline");
    pl.setAttribute("points", pts.join(" "));
    pl.setAttribute("class", "rod");
    pl.setAttribute("stroke", STRUT_COLOURS[r]);
    svg.appendChild(pl);
  }
  box.appendChild(svg);
  const legend = el("ul", { class: "legend" });
  for (let r = 0; r < 6; r++) {
    const li = el("li");
    const sw = el("span", { class: "swatch" });
    sw.style.background = STRUT_COLOURS[r];
    li.append(sw, document.createTextNode(`rod ${r + 1}: ${num(first[r], 1)} → ${num(last[r], 1)} mm`));
    legend.appendChild(li);
  }
  box.appendChild(legend);
}

function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw || 1));
  for (const m of [1, 2, 5, 10]) if (raw <= m * p) return m * p;
  return 10 * p;
}
