// Small DOM helpers. Every server string placed into innerHTML goes through esc().

export const $ = (id) => document.getElementById(id);
const ESCAPES = { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" };
export const esc = (v) => String(v ?? "").replace(/[&<>"']/g, (c) => ESCAPES[c]);
export function fmt(v, d = 3) { return v === null || v === undefined ? "—" : Number(v).toFixed(d); }
export function msg(id, text) { $(id).textContent = text; }
export const VIEW_LAYOUT = (title, extra) => Object.assign({ title: { text: title, font: { size: 13 } }, height: 340,
  margin: { l: 50, r: 10, t: 36, b: 40 } }, extra || {});
export const PLOT_CONFIG = { displaylogo: false, responsive: true };
