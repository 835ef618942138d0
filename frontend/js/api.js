// REST calls with the bearer token, when the page has one.

export function token() { return localStorage.getItem("smasense-token"); }

export function authHeaders() { return token() ? { Authorization: "Bearer " + token() } : {}; }

export async function api(method, path, body) {
  const headers = { "Content-Type": "application/json", ...authHeaders() };
  const res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  if (res.status === 401 && method !== "GET") {
    const t = prompt("This server needs its API token:");
    if (t) { localStorage.setItem("smasense-token", t); return api(method, path, body); }
  }
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch (e) { data = { detail: text }; }
  if (!res.ok) {
    const detail = data && data.detail;
    // a 422 names its field and says why in ``message``; other errors say it in ``detail``
    const err = new Error((data && data.message) || (detail && (typeof detail === "string" ? detail : JSON.stringify(detail)))
      || res.statusText);
    err.status = res.status; err.field = data && data.field; err.detail = detail;
    throw err;
  }
  return data;
}
