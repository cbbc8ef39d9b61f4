// The 3D view: an iframe of the viser scene the API names (GET /api/v1/scene), or a notice.

import * as api from "./api.js";

/** Show the viser scene; ``reload`` reconnects it (a new connection shows the newest plan). */
export async function loadScene(reload, offered = true) {
  const statusEl = document.getElementById("view3d-status");
  const wrap = document.getElementById("view3d-frame");
  if (!offered) {
    statusEl.textContent = "3D view unavailable: this server has no 3D scene (no /api/v1/scene).";
    statusEl.dataset.state = "unavailable";
    return;
  }
  let info;
  try {
    info = await api.get("scene");
  } catch (err) {
    wrap.replaceChildren();
    const why = err instanceof api.ApiError
      ? err.status === 404
        ? "this server has no 3D scene"
        : (err.body && (err.body.detail || err.body.error)) || `HTTP ${err.status}`
      : err.message;
    statusEl.textContent = `3D view unavailable: ${why}.`;
    statusEl.dataset.state = "unavailable";
    return;
  }
  // a scene bound to every interface (0.0.0.0, ::) is reached at the page's own host
  const url = new URL(info.url);
  if (["0.0.0.0", "[::]", "::"].includes(url.hostname)) url.hostname = window.location.hostname;
  info.url = url.href;
  let frame = wrap.querySelector("iframe");
  if (!frame) {
    frame = document.createElement("iframe");
    frame.title = "3D view of the case and the planned motion (viser)";
    frame.id = "scene-frame";
    wrap.replaceChildren(frame);
    reload = true;
  }
  if (reload || frame.src !== info.url) frame.src = info.url;
  statusEl.textContent = "3D view: choose the case and plan in the viewer's panel; it opens on the newest finished plan.";
  statusEl.dataset.state = "available";
}
