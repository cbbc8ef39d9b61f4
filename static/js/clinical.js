// Issue 10's terms on the page: entry mode (poses or clinical), structures at risk and strut
// sizes as lists, a stored case's signed clinical values shown with their labels, and the
// plan's clinical blocks (derived poses, mounting check, remaining deformity per day).

import { num } from "./results.js";

const $ = (id) => document.getElementById(id);

function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

/** The six deformity fields: signed key, labelled key, unit key, + label, - label. */
export const DEFORMITY = [
  ["ap_angulation_deg", "ap_angulation", "deg", "varus", "valgus", "AP angulation"],
  ["ap_translation_mm", "ap_translation", "mm", "medial", "lateral", "AP translation"],
  ["lateral_angulation_deg", "lateral_angulation", "deg", "recurvatum", "procurvatum", "lateral angulation"],
  ["lateral_translation_mm", "lateral_translation", "mm", "anterior", "posterior", "lateral translation"],
  ["axial_rotation_deg", "axial_rotation", "deg", "internal", "external", "axial rotation"],
  ["axial_translation_mm", "axial_translation", "mm", "long", "short", "axial translation"],
];

/** The mounting offsets; the axial one's + label depends on the reference fragment. */
function mountingLabels(reference) {
  return [
    ["ap_offset_mm", "ap_offset", "mm", "medial", "lateral"],
    ["lateral_offset_mm", "lateral_offset", "mm", "anterior", "posterior"],
    ["axial_offset_mm", "axial_offset", "mm", reference === "distal" ? "proximal" : "distal",
      reference === "distal" ? "distal" : "proximal"],
  ];
}

/** A clinical entry with every signed value (``ap_angulation_deg: -6``) written as its
 * magnitude and label (``ap_angulation: {deg: 6, label: "valgus"}``), as the form shows it. */
export function labelledEntry(entry) {
  const out = structuredClone(entry);
  const convert = (block, table) => {
    if (!block) return;
    for (const [signed, labelled, unit, pos, neg] of table) {
      const v = block[signed];
      if (typeof v !== "number") continue;
      delete block[signed];
      block[labelled] = { [unit]: Math.abs(v), label: v >= 0 ? pos : neg };
    }
  };
  convert(out.deformity, DEFORMITY);
  convert(out.mounting, mountingLabels(out.reference));
  return out;
}

/** Drop a labelled value whose magnitude was left empty (omitted = 0; its label alone
 * would be refused). */
export function pruneLabelled(entry) {
  for (const block of [entry.deformity, entry.mounting]) {
    if (!block) continue;
    for (const [key, value] of Object.entries(block)) {
      if (value && typeof value === "object" && !Array.isArray(value) && value.deg === undefined && value.mm === undefined) {
        delete block[key];
      }
    }
  }
}

// --- entry mode --------------------------------------------------------------------------

export function entryMode() {
  return $("mode-clinical").checked ? "clinical" : "poses";
}

export function setEntryMode(mode) {
  $(mode === "clinical" ? "mode-clinical" : "mode-poses").checked = true;
  syncEntryMode();
}

export function syncEntryMode() {
  const clinical = entryMode() === "clinical";
  document.querySelectorAll(".clinical-only").forEach((e) => { e.hidden = !clinical; });
  document.querySelectorAll(".poses-only").forEach((e) => { e.hidden = clinical; });
}

/** Paths the form does not send in a mode (derived from the clinical entry, or unused). */
export function skippedInMode(path) {
  if (entryMode() === "clinical") {
    return /^(start|goal|workspace)([.[]|$)/.test(path) ||
      path === "robot.base_radius_mm" || path === "robot.platform_radius_mm";
  }
  return /^clinical([.[]|$)/.test(path);
}

// --- lists: structures at risk, strut sizes ------------------------------------------------

const LISTS = {
  structures: {
    list: "structure-list",
    add: "add-structure",
    prefix: "structures_at_risk",
    noun: "structure",
    blank: { name: "", location: "fragment", point_mm: ["", "", ""], weight: "", rate_mm_per_day: "" },
    html: `
      <div class="row">
        <label class="field wide">name <input data-rel="name" data-text type="text" maxlength="80"></label>
        <label class="field">kind <select data-rel="location"><option value="fragment">fragment (moves with it)</option><option value="soft_tissue">soft tissue</option></select></label>
      </div>
      <div class="row vec" data-index-field="#.point_mm" role="group">
        <span class="vec-label">point, mm</span>
        <label class="field">x <input data-rel="point_mm[0]" inputmode="decimal"></label>
        <label class="field">y <input data-rel="point_mm[1]" inputmode="decimal"></label>
        <label class="field">z <input data-rel="point_mm[2]" inputmode="decimal"></label>
      </div>
      <div class="row">
        <label class="field">weight (soft tissue, 0–1) <input data-rel="weight" inputmode="decimal"></label>
        <label class="field">max rate, mm/day <input data-rel="rate_mm_per_day" inputmode="decimal"></label>`,
  },
  sizes: {
    list: "size-list",
    add: "add-size",
    prefix: "robot.strut_sizes",
    noun: "strut size",
    blank: { name: "", length_min_mm: "", length_max_mm: "", graduation_mm: "", colour: "" },
    html: `
      <div class="row">
        <label class="field">name <input data-rel="name" data-text type="text" maxlength="40"></label>
        <label class="field">colour <input data-rel="colour" data-text type="text" maxlength="40"></label>
      </div>
      <div class="row">
        <label class="field">length min, mm <input data-rel="length_min_mm" inputmode="decimal"></label>
        <label class="field">length max, mm <input data-rel="length_max_mm" inputmode="decimal"></label>
        <label class="field">graduation, mm <input data-rel="graduation_mm" inputmode="decimal"></label>`,
  },
};

function renumber(spec) {
  const items = document.querySelectorAll(`#${spec.list} > li`);
  items.forEach((li, k) => {
    const base = `${spec.prefix}[${k}]`;
    li.querySelectorAll(".item-number").forEach((s) => (s.textContent = String(k + 1)));
    li.querySelector("fieldset").dataset.field = base;
    li.querySelectorAll("[data-index-field]").forEach((e) => {
      e.dataset.field = e.dataset.indexField.replace("#", base);
      e.setAttribute("aria-label", `${spec.noun} ${k + 1} point, mm`);
    });
    li.querySelectorAll("[data-rel]").forEach((input) => {
      input.dataset.field = `${base}.${input.dataset.rel}`;
    });
  });
}

function getIn(obj, path) {
  let cur = obj;
  for (const m of String(path).matchAll(/([^.[\]]+)|\[(\d+)\]/g)) {
    if (cur === null || cur === undefined) return undefined;
    cur = cur[m[2] !== undefined ? Number(m[2]) : m[1]];
  }
  return cur;
}

export function addItem(kind, values) {
  const spec = LISTS[kind];
  const li = el("li", { class: "obstacle" });
  li.innerHTML = `<fieldset><legend>${spec.noun[0].toUpperCase()}${spec.noun.slice(1)} <span class="item-number"></span></legend>` +
    `${spec.html}
        <button type="button" class="remove secondary">Remove ${spec.noun} <span class="item-number"></span></button>
      </div></fieldset>`;
  $(spec.list).appendChild(li);
  li.querySelector(".remove").addEventListener("click", () => {
    const next = li.nextElementSibling || li.previousElementSibling;
    li.remove();
    renumber(spec);
    (next ? next.querySelector("input") : $(spec.add)).focus();
  });
  renumber(spec);
  const v = values || spec.blank;
  for (const input of li.querySelectorAll("[data-rel]")) {
    const x = getIn(v, input.dataset.rel);
    if (input.tagName === "SELECT") {
      if (x) input.value = String(x);
    } else {
      input.value = x === undefined || x === null ? "" : String(x);
    }
  }
  return li;
}

export function fillLists(data) {
  $("structure-list").replaceChildren();
  $("size-list").replaceChildren();
  for (const s of data.structures_at_risk || []) addItem("structures", s);
  for (const s of (data.robot && data.robot.strut_sizes) || []) addItem("sizes", s);
}

export function setupClinical(afterAdd) {
  for (const kind of Object.keys(LISTS)) {
    $(LISTS[kind].add).addEventListener("click", () => {
      const li = addItem(kind);
      afterAdd();
      li.querySelector("input").focus();
    });
  }
  $("mode-poses").addEventListener("change", syncEntryMode);
  $("mode-clinical").addEventListener("change", syncEntryMode);
  syncEntryMode();
}

// --- results in clinical terms -------------------------------------------------------------

function poseText(p) {
  return `(${p.position_mm.map((x) => num(x, 3)).join(", ")}) mm, ZYX (${p.euler_deg.map((x) => num(x, 3)).join(", ")})°`;
}

/** After saving: the poses the API derived from the clinical entry (as it stored them). */
export function showDerived(record) {
  const box = $("derived");
  box.replaceChildren();
  const c = record.case;
  if (!c.clinical) {
    box.hidden = true;
    return;
  }
  box.appendChild(el("p", { class: "summary-title" }, `Case ${record.id} v${record.version}: poses derived from the clinical entry`));
  const dl = el("dl", { class: "summary" });
  const add = (k, v) => {
    const w = el("div");
    w.append(el("dt", {}, k), el("dd", {}, v));
    dl.appendChild(w);
  };
  add("start", poseText(c.start));
  add("goal", poseText(c.goal));
  if (c.workspace) add("workspace", `(${c.workspace.low_mm.map((x) => num(x, 1)).join(", ")}) to (${c.workspace.high_mm.map((x) => num(x, 1)).join(", ")}) mm`);
  if (c.robot) add("rings", `base radius ${num(c.robot.base_radius_mm, 3)} mm, moving ring radius ${num(c.robot.platform_radius_mm, 3)} mm`);
  box.appendChild(dl);
  box.hidden = false;
}

/** One deformity in clinical words: "6.00° varus" / "3.00 mm lateral" / "0.00 mm". */
export function deformityWords(key, value) {
  const row = DEFORMITY.find((d) => d[0] === key);
  const unit = row[2] === "deg" ? "°" : " mm";
  const mag = Math.abs(value).toFixed(2);
  if (Number(mag) === 0) return `0.00${unit}`;
  return `${mag}${unit} ${value > 0 ? row[3] : row[4]}`;
}

/** The mounting check (struts as mounted against the radiographs) with the plan result. */
export function renderMountingCheck(plan) {
  const box = $("mounting-check");
  box.replaceChildren();
  const c = plan.clinical;
  if (!c) {
    box.hidden = true;
    return;
  }
  box.appendChild(el("h3", {}, "Mounting check"));
  const check = c.mounting_check;
  const p = el("p", { class: `verdict ${check ? (check.within_tolerance ? "ok" : "bad") : "neutral"}`, id: "mounting-message" },
    check ? check.message : c.mounting_check_note);
  box.appendChild(p);
  if (check && check.strut_deformity) {
    const signed = check.strut_deformity.signed;
    box.appendChild(el("p", { class: "hint" }, "The struts imply: " +
      DEFORMITY.map(([k]) => deformityWords(k, signed[k])).join(", ")));
  }
  box.appendChild(el("p", { class: "hint" }, `${c.side} limb, ${c.reference} reference; start from ${c.start_from}; ` +
    `true angulation ${num(c.deformity.true_angulation_deg, 2)}°` +
    (c.deformity.plane_deg !== null ? ` in the plane at ${num(c.deformity.plane_deg, 1)}° (from medial toward anterior)` : "")));
  box.hidden = false;
}

/** The remaining deformity per day (fixator) or per step, as a table ``table``; thinned to
 * about 200 rows for a robot track. */
export function trackTable(track, table) {
  table.replaceChildren();
  const index = track[track.index] || [];
  const every = track.kind === "fixator" ? 1 : Math.max(1, Math.ceil(index.length / 200));
  table.appendChild(el("caption", {}, `Remaining deformity (${track.kind === "fixator" ? "after each day's last session" : track.kind === "robot" ? "per time step" : "per waypoint"})`));
  const head = el("tr");
  head.appendChild(el("th", { scope: "col" }, track.index === "t_s" ? "t, s" : track.index));
  for (const d of DEFORMITY) head.appendChild(el("th", { scope: "col" }, d[5]));
  head.appendChild(el("th", { scope: "col" }, "true angulation"));
  const thead = el("thead");
  thead.appendChild(head);
  const tbody = el("tbody");
  for (let k = 0; k < index.length; k++) {
    if (k % every !== 0 && k !== index.length - 1) continue;
    const tr = el("tr");
    tr.appendChild(el("th", { scope: "row" }, track.index === "t_s" ? num(index[k], 2) : String(index[k])));
    for (const [key] of DEFORMITY) tr.appendChild(el("td", {}, deformityWords(key, track[key][k])));
    tr.appendChild(el("td", { class: "num" }, `${Number(track.true_angulation_deg[k]).toFixed(2)}°`));
    tbody.appendChild(tr);
  }
  table.append(thead, tbody);
}

export function renderTrack(plan) {
  const box = $("track-box");
  const track = plan.deformity_track;
  if (!track || !track.kind) {
    box.hidden = true;
    $("track-table").replaceChildren();
    return;
  }
  $("track-note").textContent = `${track.note}. Left at the end: ` +
    (DEFORMITY.map(([k]) => deformityWords(k, track.final.signed[k])).join(", "));
  trackTable(track, $("track-table"));
  box.hidden = false;
}
