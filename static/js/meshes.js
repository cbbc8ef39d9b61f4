// STL / PLY / OBJ meshes for the fragment and the bone (POST /api/v1/meshes), put in the case
// as "mesh_id" of the fragment or the bone cylinder.

import * as api from "./api.js";
import { clearErrors, showProblems } from "./form.js";

const TARGETS = { fragment: "fragment", bone_cylinder: "bone" };

function describe(m) {
  const [lo, hi] = m.bounds_mm;
  const f = (v) => v.map((x) => Number(x).toFixed(1)).join(", ");
  return `${m.name}: ${m.triangles} triangles, bounds [${f(lo)}] to [${f(hi)}] mm, ` +
    `${m.watertight ? "watertight" : "NOT watertight"}, volume ${Number(m.volume_mm3).toFixed(0)} mm³ (id ${m.id})`;
}

function build(box, status) {
  const target = box.dataset.meshTarget;
  const label = TARGETS[target];
  const id = `mesh-file-${label}`;
  box.innerHTML = `
    <div class="row mesh-row" data-field="${target}.mesh">
      <label class="field wide" for="${id}">${label} mesh (STL, PLY or OBJ; units mm, in the ${label === "fragment" ? "platform" : "base"} frame)
        <input type="file" id="${id}" data-upload="${target}" accept=".stl,.ply,.obj,model/stl"></label>
      <button type="button" class="upload">Upload ${label} mesh</button>
      <button type="button" class="remove secondary" hidden>Use the cylinder instead</button>
    </div>
    <input type="hidden" data-field="${target}.mesh_id" value="">
    <p class="mesh-info hint" role="status"></p>`;
  const file = box.querySelector("input[type=file]");
  const hidden = box.querySelector("input[type=hidden]");
  const info = box.querySelector(".mesh-info");
  const remove = box.querySelector(".remove");
  const sync = async () => {
    remove.hidden = !hidden.value;
    if (!hidden.value) {
      info.textContent = `No ${label} mesh: the ${label} is the cylinder above.`;
      return;
    }
    try {
      info.textContent = describe(await api.get(`meshes/${encodeURIComponent(hidden.value)}`));
    } catch (err) {
      info.textContent = `mesh ${hidden.value}: ${err.message}`;
    }
  };
  box.querySelector(".upload").addEventListener("click", async () => {
    clearErrors(box);
    if (!file.files.length) {
      info.textContent = "Choose a file first.";
      file.focus();
      return;
    }
    const form = new FormData();
    form.append("file", file.files[0]);
    form.append("name", file.files[0].name);
    info.textContent = "Uploading…";
    try {
      const { data } = await api.request("POST", "meshes", form);
      hidden.value = data.id;
      info.textContent = describe(data);
      status(`${label} mesh uploaded: ${data.triangles} triangles.`);
      remove.hidden = false;
    } catch (err) {
      info.textContent = "";
      if (err instanceof api.ApiError && err.problems.length) {
        const aliased = {};
        for (const p of err.problems) aliased[p.field] = `${target}.mesh`;
        showProblems(err.problems, { root: box, title: `The server refused the ${label} mesh`, aliases: aliased });
      } else if (err instanceof api.ApiError && err.status === 404) {
        info.textContent = "This server does not take meshes (no /api/v1/meshes).";
      } else {
        info.textContent = `Upload failed: ${err.message}`;
      }
    }
  });
  remove.addEventListener("click", () => {
    hidden.value = "";
    file.value = "";
    sync();
    file.focus();
  });
  document.addEventListener("meshes-changed", sync);
  sync();
}

export function setupMeshes(status) {
  document.querySelectorAll("[data-mesh-target]").forEach((box) => build(box, status));
}
