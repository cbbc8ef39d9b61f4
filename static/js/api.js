// The page's one door to the server: /api/v1 on this origin, with the bearer token if given.

const TOKEN_KEY = "hexaplan.token";

export class ApiError extends Error {
  /** An answer that is not 2xx: status, the API's one-line error and its problems. */
  constructor(status, body) {
    super(body && body.error ? body.error : `HTTP ${status}`);
    this.status = status;
    this.body = body || {};
    this.problems = Array.isArray(this.body.problems) ? this.body.problems : [];
  }
}

export function setToken(token) {
  if (token) sessionStorage.setItem(TOKEN_KEY, token);
  else sessionStorage.removeItem(TOKEN_KEY);
}

export function getToken() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

function headers(extra) {
  const h = { Accept: "application/json", ...(extra || {}) };
  const token = getToken();
  if (token) h.Authorization = `Bearer ${token}`;
  return h;
}

async function parse(response) {
  const type = response.headers.get("content-type") || "";
  if (type.includes("application/json")) return response.json();
  return response.text();
}

/** fetch ``path`` (under /api/v1 unless absolute); JSON in, JSON (or text) out; ApiError if not ok. */
export async function request(method, path, body, extraHeaders) {
  const url = path.startsWith("/") ? path : `/api/v1/${path}`;
  const init = { method, headers: headers(extraHeaders) };
  if (body instanceof FormData) {
    init.body = body;
  } else if (body !== undefined) {
    init.body = JSON.stringify(body);
    init.headers["Content-Type"] = "application/json";
  }
  const response = await fetch(url, init);
  const data = await parse(response);
  if (!response.ok) throw new ApiError(response.status, typeof data === "string" ? { error: data } : data);
  return { status: response.status, data, response };
}

export const get = (path) => request("GET", path).then((r) => r.data);
export const post = (path, body) => request("POST", path, body).then((r) => r.data);
export const put = (path, body) => request("PUT", path, body).then((r) => r.data);

/** The raw text of a GET (e.g. the CSV schedule). */
export async function getText(path) {
  const response = await fetch(`/api/v1/${path}`, { headers: headers({ Accept: "text/csv" }) });
  const text = await response.text();
  if (!response.ok) {
    let body;
    try { body = JSON.parse(text); } catch { body = { error: text }; }
    throw new ApiError(response.status, body);
  }
  return { text, response };
}

export const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
