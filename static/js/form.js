// The case form: case JSON <-> inputs, keep-out spheres added and removed, the API's field
// problems shown inline at the field they name.

import { entryMode, fillLists, labelledEntry, pruneLabelled, setEntryMode, skippedInMode } from "./clinical.js";

const form = () => document.getElementById("case-form");
let obstacleSerial = 0;
// the case JSON last put into the form (stored or example): keys the form does not show are
// kept from it when the form is read back
let loaded = {};

/** Split "a.b[2].c" into ["a", "b", 2, "c"]. */
export function parsePath(path) {
  const out = [];
  for (const m of String(path).matchAll(/([^.[\]]+)|\[(\d+)\]/g)) {
    out.push(m[2] !== undefined ? Number(m[2]) : m[1]);
  }
  return out;
}

function joinPath(parts) {
  let s = "";
  for (const p of parts) s += typeof p === "number" ? `[${p}]` : s ? `.${p}` : p;
  return s;
}

function setIn(obj, parts, value) {
  let cur = obj;
  parts.forEach((p, i) => {
    if (i === parts.length - 1) {
      cur[p] = value;
      return;
    }
    if (cur[p] === undefined) cur[p] = typeof parts[i + 1] === "number" ? [] : {};
    cur = cur[p];
  });
}

function getIn(obj, parts) {
  let cur = obj;
  for (const p of parts) {
    if (cur === null || cur === undefined) return undefined;
    cur = cur[p];
  }
  return cur;
}

/** A number field's value: a finite number, or the text as typed (the API names the problem). */
function readNumber(input) {
  const text = input.value.trim().replace(",", ".");
  if (text === "") return null;
  const n = Number(text);
  return Number.isFinite(n) ? n : input.value;
}

function inputs(root) {
  return [...root.querySelectorAll("input[data-field], textarea[data-field], select[data-field]")];
}

// --- keep-out spheres --------------------------------------------------------------------

export function addObstacle(ob) {
  const list = document.getElementById("obstacle-list");
  const k = list.children.length;
  const li = document.createElement("li");
  li.className = "obstacle";
  const serial = ++obstacleSerial;
  li.dataset.serial = String(serial);
  li.innerHTML = `
    <fieldset data-index-field="obstacles[#]">
      <legend>Sphere <span class="ob-number"></span></legend>
      <div class="row">
        <label class="field wide">name <input data-rel="name" type="text" maxlength="80"></label>
      </div>
      <div class="row vec" data-index-field="obstacles[#].center_mm" role="group">
        <span class="vec-label">centre, mm</span>
        <label class="field">x <input data-rel="center_mm[0]" inputmode="decimal"></label>
        <label class="field">y <input data-rel="center_mm[1]" inputmode="decimal"></label>
        <label class="field">z <input data-rel="center_mm[2]" inputmode="decimal"></label>
      </div>
      <div class="row">
        <label class="field">radius, mm <input data-rel="radius_mm" inputmode="decimal"></label>
        <label class="field">safety margin, mm <input data-rel="safety_margin_mm" inputmode="decimal"></label>
        <button type="button" class="remove secondary">Remove sphere <span class="ob-number"></span></button>
      </div>
    </fieldset>`;
  list.appendChild(li);
  li.querySelector(".remove").addEventListener("click", () => {
    const next = li.nextElementSibling || li.previousElementSibling;
    li.remove();
    renumberObstacles();
    const target = next ? next.querySelector("input") : document.getElementById("add-obstacle");
    target.focus();
  });
  renumberObstacles();
  const values = ob || { name: "", center_mm: ["", "", ""], radius_mm: "", safety_margin_mm: 0 };
  for (const input of li.querySelectorAll("input[data-rel]")) {
    const v = getIn(values, parsePath(input.dataset.rel));
    input.value = v === undefined || v === null ? "" : String(v);
  }
  return li;
}

/** Keep the obstacles' data-field paths and numbers in list order. */
function renumberObstacles() {
  const items = document.querySelectorAll("#obstacle-list > li");
  items.forEach((li, k) => {
    li.querySelectorAll(".ob-number").forEach((s) => (s.textContent = String(k + 1)));
    li.querySelectorAll("[data-index-field]").forEach((el) => {
      el.dataset.field = el.dataset.indexField.replace("#", String(k));
    });
    li.querySelectorAll("input[data-rel]").forEach((input) => {
      input.dataset.field = `obstacles[${k}].${input.dataset.rel}`;
    });
    const group = li.querySelector(".vec");
    group.setAttribute("aria-label", `sphere ${k + 1} centre, mm`);
  });
}

// --- read and fill ---------------------------------------------------------------------

const TEXT_FIELDS = new Set(["name", "description"]);

/** Delete ``parts`` from ``obj`` (no-op when absent). */
function deleteIn(obj, parts) {
  const parent = getIn(obj, parts.slice(0, -1));
  if (parent && typeof parent === "object") delete parent[parts[parts.length - 1]];
}

/** ``base`` overlaid with ``top``: objects merged key by key, anything else (numbers, text,
 * arrays) taken from ``top``. */
function overlay(base, top) {
  if (!base || typeof base !== "object" || Array.isArray(base) || !top || typeof top !== "object" || Array.isArray(top)) {
    return top;
  }
  const out = { ...base };
  for (const [k, v] of Object.entries(top)) out[k] = k in base ? overlay(base[k], v) : v;
  return out;
}

/** The case JSON the form describes (numbers as typed; the API validates), over the case
 * last loaded into the form: keys the form does not show are kept, the form's own fields
 * replace theirs, and a field left empty drops the stored value (the API's default applies). */
export function readCase() {
  const data = { euler_convention: "ZYX", obstacles: [], structures_at_risk: [] };
  const omitted = [];
  const boneOn = document.getElementById("bone-on").checked;
  const fragmentOn = document.getElementById("fragment-on").checked;
  for (const input of inputs(form())) {
    const field = input.dataset.field;
    if (!field) continue;
    const parts = parsePath(field);
    if (parts[0] === "bone_cylinder" && !boneOn) continue;
    if (parts[0] === "fragment" && !fragmentOn) continue;
    if (skippedInMode(field)) continue;
    if (input.type === "hidden") {
      if (input.value) setIn(data, parts, input.value);
      continue;
    }
    const text = TEXT_FIELDS.has(field) || input.dataset.rel === "name" || input.tagName === "SELECT";
    let value;
    if (input.dataset.text !== undefined) value = input.value.trim() === "" ? null : input.value.trim();
    else value = text ? input.value : readNumber(input);
    // an empty field with a name of its own is left out (the API's default applies, or it
    // says the field is required); an empty vector entry is sent as null (named by index)
    if (value === null && typeof parts[parts.length - 1] !== "number") {
      omitted.push(parts);
      continue;
    }
    setIn(data, parts, value);
  }
  if (Array.isArray(data.strut_colours) && data.strut_colours.every((c) => c === null)) {
    delete data.strut_colours; // no colours given: none (all six, or none)
    omitted.push(["strut_colours"]);
  }
  data.robot = data.robot || {};
  data.robot.strut_sizes = data.robot.strut_sizes || [];
  const clinical = entryMode() === "clinical";
  const base = structuredClone(loaded);
  if (clinical) {
    pruneLabelled(data.clinical);
    for (const key of ["start", "goal", "workspace"]) delete base[key]; // derived again
    if (base.robot) {
      delete base.robot.base_radius_mm; // the ring diameters set them
      delete base.robot.platform_radius_mm;
    }
    if (base.clinical) {
      delete base.clinical.deformity; // the form holds every deformity and mounting value
      delete base.clinical.mounting;
    }
  } else {
    delete base.clinical;
  }
  const out = overlay(base, data);
  for (const parts of omitted) deleteIn(out, parts);
  if (!boneOn) out.bone_cylinder = null;
  if (!fragmentOn) delete out.fragment;
  return out;
}

/** Put a case JSON into the form (every field the form has; the others are kept for
 * :func:`readCase`). A clinical entry's signed values are shown with their labels. */
export function fillCase(input) {
  clearErrors();
  loaded = structuredClone(input);
  const data = structuredClone(input);
  if (data.clinical) data.clinical = labelledEntry(data.clinical);
  setEntryMode(data.clinical ? "clinical" : "poses");
  document.getElementById("obstacle-list").replaceChildren();
  for (const ob of data.obstacles || []) addObstacle(ob);
  fillLists(data);
  const bone = document.getElementById("bone-on");
  bone.checked = Boolean(data.bone_cylinder);
  const fragment = document.getElementById("fragment-on");
  fragment.checked = Boolean(data.fragment);
  syncToggles();
  for (const input of inputs(form())) {
    if (input.dataset.rel) continue;
    const v = getIn(data, parsePath(input.dataset.field));
    if (v === undefined || v === null) {
      if (input.type === "hidden" || input.dataset.text !== undefined || /^clinical[.]/.test(input.dataset.field)) {
        if (input.tagName !== "SELECT") input.value = "";
      }
      continue;
    }
    input.value = String(v);
  }
  document.dispatchEvent(new CustomEvent("meshes-changed"));
}

/** Fill the robot fields (and the hint) from the server's default robot. */
export function fillRobotDefaults(robot) {
  for (const [key, value] of Object.entries(robot)) {
    if (Array.isArray(value)) {
      value.forEach((v, i) => {
        const input = form().querySelector(`[data-field="robot.${key}[${i}]"]`);
        if (input && input.value === "") input.value = String(v);
      });
    } else {
      const input = form().querySelector(`[data-field="robot.${key}"]`);
      if (input && input.value === "") input.value = String(value);
    }
  }
  document.getElementById("robot-defaults").textContent =
    `Default robot: rods ${robot.rod_length_min_mm}–${robot.rod_length_max_mm} mm, ` +
    `hinges at most ${robot.hinge_angle_max_deg}°, rod diameter ${robot.rod_diameter_mm} mm; ` +
    "every rod and all twelve hinges are checked against these limits at every state.";
}

export function syncToggles() {
  document.getElementById("bone-fields").hidden = !document.getElementById("bone-on").checked;
  document.getElementById("fragment-fields").hidden = !document.getElementById("fragment-on").checked;
}

// --- allowed ranges from the OpenAPI document ---------------------------------------------

function resolve(schema, doc) {
  let s = schema;
  for (let i = 0; i < 8 && s; i++) {
    if (s.$ref) s = doc.components.schemas[s.$ref.split("/").pop()];
    else if (s.anyOf) s = s.anyOf.find((x) => x.type !== "null") || s.anyOf[0];
    else if (s.allOf && s.allOf.length === 1) s = s.allOf[0];
    else break;
  }
  return s;
}

function schemaAt(doc, root, parts) {
  let s = resolve(root, doc);
  for (const p of parts) {
    if (!s) return null;
    s = typeof p === "number" ? resolve(s.items, doc) : resolve((s.properties || {})[p], doc);
  }
  return s;
}

function rangeText(s) {
  const lo = s.exclusiveMinimum !== undefined ? `> ${s.exclusiveMinimum}` : s.minimum !== undefined ? `≥ ${s.minimum}` : "";
  const hi = s.exclusiveMaximum !== undefined ? `< ${s.exclusiveMaximum}` : s.maximum !== undefined ? `≤ ${s.maximum}` : "";
  return [lo, hi].filter(Boolean).join(", ");
}

/** Show each number field's allowed range (from the API's own schema) as its title; in
 * ``visible`` containers (the robot's limits) also as a hint beside the field. */
export function showRanges(doc, root, container, visible = false) {
  for (const input of inputs(container)) {
    if (input.type === "hidden" || input.tagName === "SELECT") continue;
    const s = schemaAt(doc, root, parsePath(input.dataset.field));
    if (!s || (s.type !== "number" && s.type !== "integer")) continue;
    if (s.default !== undefined && s.default !== null && !input.placeholder) {
      input.placeholder = String(s.default); // left empty, the default applies
    }
    const text = rangeText(s);
    if (!text) continue;
    input.title = `allowed: ${text}`;
    input.dataset.range = text;
    const label = input.closest("label");
    if (visible && label && !label.classList.contains("narrow") && !label.querySelector(".range")) {
      const hint = document.createElement("span");
      hint.className = "range";
      hint.textContent = `allowed ${text}`;
      label.appendChild(hint);
    }
  }
}

// --- field problems ------------------------------------------------------------------------

export function clearErrors(root = document) {
  root.querySelectorAll(".field-error").forEach((e) => e.remove());
  root.querySelectorAll("[aria-invalid]").forEach((e) => {
    e.removeAttribute("aria-invalid");
    e.removeAttribute("aria-describedby");
  });
  root.querySelectorAll(".has-error").forEach((e) => e.classList.remove("has-error"));
  if (root === document) {
    for (const id of ["error-summary", "plan-error-summary", "fu-error-summary"]) {
      const summary = document.getElementById(id);
      summary.hidden = true;
      summary.replaceChildren();
    }
  }
}

function fmt(v) {
  if (v === null || v === undefined) return "";
  return typeof v === "string" ? v : JSON.stringify(v);
}

let errorSerial = 0;

/** The element a field path names: the exact field, else its nearest named parent. */
export function elementFor(root, field, aliases = {}) {
  let parts = parsePath(aliases[field] || field);
  while (parts.length) {
    const path = joinPath(parts);
    const el = root.querySelector(`[data-field="${CSS.escape(path)}"]`);
    // a field the entry mode hides (a derived start) is named in the summary only
    if (el && el.closest("[hidden]")) return null;
    if (el) return el;
    // start.rod_lengths[4] -> start.rod_lengths -> start (a pose problem names the pose)
    parts = parts.slice(0, -1);
  }
  return null;
}

/** Show each problem next to the field it names; the rest (and a summary) at the top. */
export function showProblems(problems, { root = form(), title = "The server refused the case", aliases = {}, summaryId = "error-summary" } = {}) {
  const summary = document.getElementById(summaryId);
  const list = document.createElement("ul");
  let first = null;
  let firstControl = null;
  for (const p of problems) {
    const el = elementFor(root, p.field, aliases);
    const li = document.createElement("li");
    const text = `${p.field}: ${p.message}` +
      (p.value !== null && p.value !== undefined ? ` (value ${fmt(p.value)}` : "") +
      (p.limit !== null && p.limit !== undefined ? `${p.value !== null && p.value !== undefined ? ", " : " ("}limit ${fmt(p.limit)})` : p.value !== null && p.value !== undefined ? ")" : "");
    if (el) {
      const id = `err-${++errorSerial}`;
      const msg = document.createElement("p");
      msg.className = "field-error";
      msg.id = id;
      msg.dataset.forField = p.field;
      msg.textContent = text;
      const control = el.matches("input, select, textarea") ? el : null;
      if (control) {
        control.setAttribute("aria-invalid", "true");
        const before = control.getAttribute("aria-describedby");
        control.setAttribute("aria-describedby", before ? `${before} ${id}` : id);
        const label = control.closest("label") || control;
        label.classList.add("has-error");
        label.insertAdjacentElement("afterend", msg);
      } else {
        el.classList.add("has-error");
        const anchor = el.matches("fieldset") ? el.querySelector("legend") : null;
        if (anchor) anchor.insertAdjacentElement("afterend", msg);
        else el.appendChild(msg);
      }
      // focus: the first problem at a control of its own, else the first one shown
      if (control) firstControl = firstControl || control;
      first = first || [...el.querySelectorAll("input, select, textarea")].find((c) => !c.closest("[hidden]")) || el;
      const a = document.createElement("a");
      a.href = `#${id}`;
      a.textContent = text;
      a.addEventListener("click", (ev) => {
        ev.preventDefault();
        (control || el.querySelector("input, select, textarea") || msg).focus();
      });
      li.appendChild(a);
    } else {
      li.textContent = text;
    }
    list.appendChild(li);
  }
  const h = document.createElement("p");
  h.className = "summary-title";
  h.textContent = `${title}: ${problems.length} problem${problems.length === 1 ? "" : "s"}`;
  summary.replaceChildren(h, list);
  summary.hidden = false;
  summary.focus();
  return firstControl || first;
}
