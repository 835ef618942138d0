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

/** Follow a job a POST answered with (202, docs/contracts.md "Jobs") until it ends, saying its progress in
 * the element ``msgId`` with a Cancel button beside it; resolves with its result, throws its error (or
 * "cancelled"). */
export async function followJob(job, msgId, label) {
  const box = document.getElementById(msgId);
  const cancel = document.createElement("button");
  cancel.type = "button"; cancel.textContent = "Cancel"; cancel.className = "job-cancel";
  cancel.onclick = () => { cancel.disabled = true; api("POST", `/api/jobs/${job.id}/cancel`).catch(() => {}); };
  const show = (j) => {
    const p = j.progress || {};
    const count = p.total ? ` (${p.done} of ${p.total})` : "";
    box.textContent = `${label}: job ${j.id} ${j.status}${p.stage ? `, ${p.stage}` : ""}${count}${j.cancel_requested && j.status === "running" ? ", cancelling…" : ""} `;
    box.appendChild(cancel);
  };
  let j = job;
  while (j.status === "queued" || j.status === "running") {
    show(j);
    j = await api("GET", `/api/jobs/${job.id}?wait_s=1`);
  }
  cancel.remove();
  if (j.status === "completed") return j.result;
  const err = new Error(j.status === "cancelled" ? `${label}: cancelled` : `${label} failed: ${j.error}`);
  err.field = j.field;
  throw err;
}
