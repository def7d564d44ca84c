// antid's page: every view is drawn from the JSON API (/v1), the contract; charts are uPlot.
// Each call sends X-Antid-Request (the session cookie's cross-site rule, service/web/session.py).
"use strict";

const app = document.getElementById("app");
const MODE_COLORS = ["#1f5fa8", "#d1495b", "#2e933c", "#8e44ad", "#e08e0b", "#00798c"];

// --- small helpers -------------------------------------------------------------------------

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

class ApiError extends Error {
  constructor(status, detail) { super(detail); this.status = status; }
}

async function api(path, opts = {}) {
  const headers = Object.assign({"X-Antid-Request": "1"}, opts.headers || {});
  let body = opts.body;
  if (body !== undefined && !(body instanceof Blob)) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(body);
  }
  const r = await fetch(path, {method: opts.method || "GET", headers, body, credentials: "same-origin"});
  if (r.status === 401) {
    location.href = "/login?next=" + encodeURIComponent(location.pathname + location.search);
    throw new ApiError(401, "signed out");
  }
  const data = r.headers.get("content-type", "").includes("json") ? await r.json() : await r.text();
  if (!r.ok) throw new ApiError(r.status, (data && data.detail) || `HTTP ${r.status}`);
  return data;
}

function fmt(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "—";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(digits - 1);
  return v.toPrecision(digits).replace(/\.?0+$/, (m) => (m.includes(".") ? "" : m));
}
const fmtHz = (v) => (v === null || v === undefined ? "—" : v.toFixed(4));
const fmtPct = (v) => (v === null || v === undefined ? "—" : (v >= 0 ? "+" : "") + v.toFixed(1) + " %");
const fmtCi = (ci, f = fmt) => (ci ? `[${f(ci[0])}, ${f(ci[1])}]` : "—");
const day = (iso) => (iso ? iso.slice(0, 10) : "—");
const when = (iso) => (iso ? iso.slice(0, 16).replace("T", " ") : "—");
const enc = encodeURIComponent;
const axisPath = (a, x) => `/axes/${enc(a ?? "-")}/${enc(x ?? "-")}`;

function verdictBadge(v) {
  if (!v) return el("span", {class: "badge", text: "not validated"});
  const cls = v === "consistent" ? "ok" : v === "not consistent" ? "bad" : "warn";
  return el("span", {class: `badge ${cls}`, "data-verdict": v, text: v});
}

function table(head, rows, attrs) {
  return el("table", attrs || {},
    el("thead", {}, el("tr", {}, head.map((h) => (h instanceof Node ? h : el("th", {class: /^[#fζ]|Hz|%|value|Δ/.test(h) ? "num" : null, text: h}))))),
    el("tbody", {}, rows));
}

function ready(extra) {   // the page is drawn: the browser test and the load-time bench wait for it
  document.body.dataset.ready = "1";
  window.antidReady = performance.now();
  if (extra) Object.assign(document.body.dataset, extra);
}

function fail(err) {
  app.replaceChildren(el("div", {class: "card error", role: "alert"}, el("strong", {text: "Error: "}), err.message));
  ready({error: "1"});
}

// --- frequency responses --------------------------------------------------------------------

// /frf of an antid.model/1 document: real/imag; of antid.model/2 (and /measured): H[output][input] of {re, im}
function frfMatrix(p) {
  if (p.H) return {f: p.frequency_hz, H: p.H, coherence: p.coherence};
  return {f: p.frequency_hz, H: [[{re: p.real, im: p.imag}]]};
}

function bodeOf(h) {   // magnitude (dB) and unwrapped phase (deg) of one element
  const mag = [], ph = [];
  let prev = null, turn = 0;
  for (let k = 0; k < h.re.length; k++) {
    const re = h.re[k], im = h.im[k];
    if (re === null || im === null) { mag.push(null); ph.push(null); continue; }
    mag.push(20 * Math.log10(Math.hypot(re, im)));
    let a = Math.atan2(im, re) * 180 / Math.PI;
    if (prev !== null) {
      while (a + turn - prev > 180) turn -= 360;
      while (a + turn - prev < -180) turn += 360;
    }
    prev = a + turn;
    ph.push(prev);
  }
  return {mag, ph};
}

function modeLines(freqs) {   // vertical dashed lines at the modes' frequencies
  return (u) => {
    const ctx = u.ctx;
    ctx.save();
    ctx.setLineDash([4, 4]);
    ctx.strokeStyle = "#9aa7b4";
    ctx.lineWidth = 1;
    for (const f of freqs) {
      const x = u.valToPos(f, "x", true);
      if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
      ctx.beginPath();
      ctx.moveTo(x, u.bbox.top);
      ctx.lineTo(x, u.bbox.top + u.bbox.height);
      ctx.stroke();
    }
    ctx.restore();
  };
}

// One Bode element: traces [{label, f, h, color, dash, points}] on one log-frequency axis (zoom by
// dragging, double-click to reset, values at the cursor in the legend; magnitude and phase share it).
function bodeCharts(container, traces, opts) {
  const width = Math.max(320, (opts.width || container.clientWidth || 600) - 16);
  const tables = traces.map((t) => { const b = bodeOf(t.h); return [t.f, b.mag, b.ph]; });
  const magData = uPlot.join(tables.map((t) => [t[0], t[1]]));
  const phData = uPlot.join(tables.map((t) => [t[0], t[2]]));
  const sync = uPlot.sync(opts.sync || "bode");
  const series = (unit) => [{label: "f [Hz]", value: (u, v) => (v === null ? "—" : fmt(v, 4))}].concat(traces.map((t) => ({
    label: t.label, stroke: t.color, width: t.points ? 0 : 1.6, dash: t.dash, spanGaps: true,
    points: t.points ? {show: true, size: 3, fill: t.color, stroke: t.color} : {show: false},
    paths: t.points ? () => null : undefined,
    value: (u, v) => (v === null || v === undefined ? "—" : v.toFixed(2) + " " + unit),
  })));
  const common = (unit, label) => ({
    width, height: opts.height || 220,
    scales: {x: {distr: 3, time: false}},
    axes: [{label: unit === "dB" ? null : "frequency [Hz]", values: (u, vals) => vals.map((v) => (v === null ? "" : fmt(v, 3)))},
           {label, size: 60}],
    cursor: {sync: {key: sync.key}, drag: {x: true, y: false}},
    hooks: {draw: [modeLines(opts.modes || [])]},
    legend: {live: true},
  });
  const magDiv = el("div", {class: "bode-mag"}), phDiv = el("div", {class: "bode-phase"});
  container.append(magDiv, phDiv);
  const mag = new uPlot({...common("dB", opts.magLabel || "|H| [dB]"), series: series("dB")}, magData, magDiv);
  const ph = new uPlot({...common("°", "phase [°]"), series: series("°")}, phData, phDiv);
  const zoom = (u) => {   // a zoom on one is a zoom on both
    const other = u === mag ? ph : mag;
    const {min, max} = u.scales.x;
    if (other.scales.x.min !== min || other.scales.x.max !== max) other.setScale("x", {min, max});
  };
  mag.hooks.setScale = [(u, key) => key === "x" && zoom(u)];
  ph.hooks.setScale = [(u, key) => key === "x" && zoom(u)];
  for (const u of [mag, ph]) {
    u.over.addEventListener("dblclick", () => {
      const f = magData[0];
      u.setScale("x", {min: f[0], max: f[f.length - 1]});
    });
  }
  return [mag, ph];
}

// --- the fleet ------------------------------------------------------------------------------

function driveCell(drive) {
  const parts = Object.entries(drive || {}).map(([name, p]) => {
    const dev = p.analytical ? 100 * (p.value / p.analytical - 1) : null;
    return el("div", {}, el("span", {class: "muted", text: name + " "}), fmt(p.value),
              dev === null ? "" : el("span", {class: Math.abs(dev) > 10 ? "badge warn" : "badge", text: fmtPct(dev)}),
              p.identifiable ? "" : el("span", {class: "muted", text: " (not identifiable)"}));
  });
  return parts.length ? parts : "—";
}

async function fleetPage() {
  const data = await api("/v1/antennas");
  const axes = data.axes;
  const filter = el("input", {type: "search", id: "fleet-filter", placeholder: "filter: antenna, axis, verdict, parameter…",
                              "aria-label": "filter the fleet"});
  const flaggedOnly = el("input", {type: "checkbox", id: "flagged-only"});
  const count = el("span", {class: "muted"});
  const body = el("tbody");
  const rows = axes.map((a) => {
    const l = a.latest;
    const byParam = {};
    for (const f of a.flags) (byParam[f.label] = byParam[f.label] || []).push(f);
    const flags = Object.entries(byParam).map(([label, fs]) => el("span", {class: "badge bad", dataset: {param: fs[0].parameter},
      title: fs.map((f) => `${fmtPct(f.delta_percent)} at ${day(f.time)}`).join("; "),
      text: `${label} ${fmtPct(fs[fs.length - 1].delta_percent)}${fs.length > 1 ? ` (${fs.length} changes)` : ""}`}));
    const tr = el("tr", {class: a.flags.length ? "flagged" : null, dataset: {antenna: a.antenna ?? "", axis: a.axis ?? ""}},
      el("td", {}, el("a", {href: axisPath(a.antenna, a.axis), text: a.antenna ?? "(unnamed)"})),
      el("td", {text: a.axis ?? "—"}),
      el("td", {class: "num", text: a.tests}),
      el("td", {}, l ? el("a", {href: `/models/${l.model}`, text: day(l.time)}) : "—",
         l && l.time_source !== "log clock" && l.time_source !== "log metadata" ? el("span", {class: "muted", text: " (stored)"}) : ""),
      el("td", {class: "num"}, l ? l.modes.map((m) => fmt(m.frequency_hz, 3)).join(" · ") || "—" : "—"),
      el("td", {}, l ? driveCell(l.drive) : "—"),
      el("td", {}, l ? verdictBadge(l.verdict) : "—"),
      el("td", {}, flags.length ? flags : el("span", {class: "muted", text: "none"})));
    tr._text = [a.antenna, a.axis, l && l.verdict, ...a.flags.map((f) => f.label), ...Object.keys((l && l.drive) || {})]
      .join(" ").toLowerCase();
    tr._flagged = a.flags.length > 0;
    return tr;
  });
  const apply = () => {
    const q = filter.value.trim().toLowerCase().split(/\s+/).filter(Boolean);
    let shown = 0;
    for (const tr of rows) {
      const ok = q.every((w) => tr._text.includes(w)) && (!flaggedOnly.checked || tr._flagged);
      tr.hidden = !ok;
      shown += ok;
    }
    count.textContent = `${shown} of ${rows.length} axes`;
  };
  filter.addEventListener("input", apply);
  flaggedOnly.addEventListener("change", apply);
  body.append(...rows);
  apply();
  app.replaceChildren(
    el("h1", {text: "Fleet"}),
    el("div", {class: "toolbar"}, filter, el("label", {}, flaggedOnly, " flagged changes only"), count),
    axes.length ? table(["Antenna", "Axis", "Tests", "Latest test", "Modes [Hz]", "Drive (vs analytical)", "Verdict",
                         "Flagged changes"], [], {id: "fleet"}) : el("p", {class: "card"}, "No models yet: ",
                                                                     el("a", {href: "/logs", text: "upload a log"}), " and identify it."));
  const t = app.querySelector("#fleet");
  if (t) t.querySelector("tbody").replaceWith(body);
  ready();
}

// --- an axis's trend ------------------------------------------------------------------------

function trendChart(p, width, target) {
  const xs = p.points.map((q) => Date.parse(q.time) / 1000);
  const v = p.points.map((q) => q.value);
  const lo = p.points.map((q) => (q.ci95 ? q.ci95[0] : null));
  const hi = p.points.map((q) => (q.ci95 ? q.ci95[1] : null));
  const an = p.points.map(() => p.analytical);
  const flagged = p.points.map((q) => (q.flagged ? q.value : null));
  const unit = p.unit ? ` ${p.unit}` : "";
  const val = (u, x) => (x === null || x === undefined ? "—" : fmt(x) + unit);
  const pad = xs.length > 1 ? 0 : 86400 * 30;
  const opts = {
    width, height: 190,
    scales: {x: {time: true, range: (u, mn, mx) => [mn - pad - (mx - mn) * 0.05, mx + pad + (mx - mn) * 0.05]},
             y: {range: (u, mn, mx) => {
               const all = [mn, mx, p.analytical].filter((x) => x !== null && x !== undefined);
               const a = Math.min(...all), b = Math.max(...all), d = (b - a) * 0.08 || Math.abs(a) * 0.05 || 1;
               return [a - d, b + d];
             }}},
    series: [{},
      {label: "95 % low", stroke: "#9bb7d8", width: 1, dash: [2, 3], value: val, points: {show: false}},
      {label: "95 % high", stroke: "#9bb7d8", width: 1, dash: [2, 3], value: val, points: {show: false}},
      {label: p.label, stroke: "#1f5fa8", width: 2, value: val, points: {show: true, size: 7, fill: "#1f5fa8"}},
      {label: "analytical", stroke: "#7a7a7a", width: 1.5, dash: [8, 5], value: val, points: {show: false}},
      {label: "flagged", stroke: "#b00020", width: 0, paths: () => null, value: val,
       points: {show: true, size: 13, fill: "rgba(176,0,32,.25)", stroke: "#b00020", width: 2}}],
    bands: [{series: [2, 1], fill: "rgba(31,95,168,.12)"}],
    axes: [{}, {size: 70, values: (u, vals) => vals.map((x) => fmt(x, 3))}],
    legend: {live: true},
  };
  return new uPlot(opts, [xs, lo, hi, v, an, flagged], target);
}

async function trendPage(antenna, axis) {
  const t = await api(`/v1/antennas/${enc(antenna)}/axes/${enc(axis)}/trend`);
  const charts = [];
  const cards = t.parameters.filter((p) => p.points.length).map((p) => {
    const last = p.points[p.points.length - 1];
    const dev = p.analytical ? 100 * (last.value / p.analytical - 1) : null;
    const card = el("div", {class: "chart" + (p.flags.length ? " flagged" : ""), dataset: {param: p.name}},
      el("h3", {}, p.label, p.unit ? el("span", {class: "muted", text: ` [${p.unit}]`}) : "", " ",
         p.flags.length ? el("span", {class: "badge bad", text: `${p.flags.length} flagged change${p.flags.length > 1 ? "s" : ""}`}) : "",
         dev === null ? "" : el("span", {class: "badge", text: `latest ${fmtPct(dev)} vs analytical`})));
    const slot = el("div");
    card.append(slot);
    charts.push([p, slot]);
    card.append(el("details", {}, el("summary", {text: "values"}),
      table(["test", "value", "95 % interval", ""], p.points.map((q) => el("tr", {class: q.flagged ? "flagged" : null},
        el("td", {}, el("a", {href: `/models/${q.model}`, text: day(q.time)})),
        el("td", {class: "num", "data-value": q.value, text: fmt(q.value, 5)}),
        el("td", {class: "num", text: q.identifiable ? fmtCi(q.ci95) : "not identifiable"}),
        el("td", {}, q.flagged ? el("span", {class: "badge bad", text: "changed"}) : ""))))));
    return card;
  });
  const flags = t.parameters.filter((p) => p.flags.length).map((p) => el("li", {"data-param": p.name, dataset: {changes: p.flags.length}},
    el("strong", {text: p.label + ": "}),
    p.flags.map((f) => `${fmtPct(f.delta_percent)} (${fmt(f.delta)}${p.unit ? " " + p.unit : ""}) at ${day(f.time)}`).join("; ")));
  const latest = t.tests[t.tests.length - 1];
  app.replaceChildren(
    el("h1", {}, `${antenna === "-" ? "(unnamed)" : antenna} · ${axis === "-" ? "—" : axis}`,
       el("span", {class: "muted", text: ` — trend over ${t.tests.length} test${t.tests.length === 1 ? "" : "s"}`})),
    el("div", {class: "card"},
      el("div", {class: "toolbar"},
        latest ? el("a", {href: `/models/${latest.model}`, text: "latest model"}) : "",
        t.tests.length > 1 ? el("a", {href: `/compare?a=${t.tests[0].model}&b=${latest.model}`, text: "compare first and latest"}) : "",
        el("span", {class: "muted", text: `analytical: ${t.analytical || "none (no analytical model of this axis, no design)"}`})),
      el("p", {class: "hint"}, `A change is flagged when ${t.rule.flag}. Modes are ${t.rule.modes}. Test time: ${t.rule.time}.`),
      flags.length ? el("div", {id: "flags"}, el("strong", {class: "error", text: "Flagged changes"}), el("ul", {}, flags))
                   : el("p", {id: "flags", class: "muted", text: "No change larger than the intervals allow."})),
    el("div", {class: "grid trend", id: "trend"}, cards),
    el("h2", {text: "Tests"}),
    table(["time", "source", "model", "verdict"], t.tests.map((x) => el("tr", {},
      el("td", {text: when(x.time)}), el("td", {class: "muted", text: x.time_source}),
      el("td", {}, el("a", {href: `/models/${x.model}`, text: x.model.slice(0, 8)})), el("td", {}, verdictBadge(x.verdict))))));
  for (const [p, slot] of charts) trendChart(p, slot.clientWidth, slot);   // sized by their cards, now laid out
  ready();
}

// --- a model --------------------------------------------------------------------------------

function channels(doc) {
  const ins = doc.inputs || (doc.input ? [doc.input] : []);
  const outs = doc.outputs || (doc.output ? [doc.output] : []);
  return {ins, outs};
}

function shapeText(s, k) {
  if (!s || !s.re) return "—";
  const re = s.re[k], im = s.im ? s.im[k] : 0;
  return `${fmt(Math.hypot(re, im), 3)} ∠${(Math.atan2(im, re) * 180 / Math.PI).toFixed(0)}°`;
}

function modesTable(doc) {
  const {outs} = channels(doc);
  const multi = outs.length > 1;
  const head = ["#", "kind", "f [Hz]", "f 95 %", "ζ", "ζ 95 %", "HSV"].concat(multi ? outs.map((o) => `shape ${o.selector}`) : []);
  const rows = (doc.modes || []).map((m, i) => el("tr", {dataset: {mode: i}},
    el("td", {class: "num", text: i + 1}),
    el("td", m.resolved === false ? {class: "unresolved", text: "unresolved",
      title: "the data do not pin this pole pair to one mode (interval wider than its bandwidth, damping beyond a factor of 2, or two shapes)"}
      : {text: m.kind}),
    el("td", {class: "num mode-frequency", "data-value": m.frequency_hz, title: String(m.frequency_hz), text: fmtHz(m.frequency_hz)}),
    el("td", {class: "num", text: m.ci95 ? fmtCi(m.ci95.frequency_hz, fmtHz) : "—"}),
    el("td", {class: "num mode-damping", "data-value": m.damping, text: fmt(m.damping, 4)}),
    el("td", {class: "num", text: m.ci95 ? fmtCi(m.ci95.damping) : "—"}),
    el("td", {class: "num", text: fmt(m.hankel_singular_value, 3)}),
    multi ? outs.map((o, k) => el("td", {class: "num", text: shapeText(m.shape, k)})) : []));
  return table(head, rows, {id: "modes"});
}

function driveTable(drive) {
  const rows = Object.entries(drive || {}).map(([name, p]) => el("tr", {dataset: {param: name}},
    el("td", {text: name}), el("td", {class: "num", "data-value": p.value, text: fmt(p.value, 5)}),
    el("td", {class: "num", text: fmtCi(p.ci95)}), el("td", {class: "num", text: fmt(p.analytical, 5)}),
    el("td", {class: "num", text: p.analytical ? fmtPct(100 * (p.value / p.analytical - 1)) : "—"}),
    el("td", {text: p.identifiable === false ? "no" : "yes"}), el("td", {text: p.unit || ""})));
  return rows.length ? table(["parameter", "value", "95 % interval", "analytical", "Δ vs analytical", "identifiable", "unit"], rows, {id: "drive"})
                     : el("p", {class: "muted", text: "No drive fit (identify with a design to fit k_g, J_m)."});
}

function validationBlock(v) {
  if (!v || !Object.keys(v).length) return el("p", {class: "muted", text: "Not validated on held-out data."});
  const figs = [["simulation fit", v.fit_percent, "%"], ["rate fit", v.rate_fit_percent, "%"],
                ["excited-band fit", v.band_fit_percent, "%"], ["1-step prediction fit", v.prediction_fit_percent, "%"],
                ["innovation whiteness p", v.innovation_whiteness_p, ""], ["NIS mean", v.nis_mean, ""], ["NIS p", v.nis_p, ""]]
    .filter((x) => x[1] !== undefined && x[1] !== null);
  const bands = (v.frf_bands || []).map((b) => el("tr", {},
    el("td", {class: "num", text: `${fmt(b.f_lo, 3)}–${fmt(b.f_hi, 3)}`}), el("td", {class: "num", text: b.n_lines}),
    el("td", {class: "num", text: fmt(b.error_db, 3)}), el("td", {class: "num", text: fmt(b.sigma_db, 3)}),
    el("td", {class: "num", text: fmt(b.p_value, 3)}),
    el("td", {}, !b.judged ? el("span", {class: "badge", text: "not judged"}) : b.passed ? el("span", {class: "badge ok", text: "pass"})
                                                                                  : el("span", {class: "badge bad", text: "fail"}))));
  return el("div", {id: "validation"},
    el("p", {}, "Verdict: ", verdictBadge(v.verdict), v.split ? el("span", {class: "muted", text: ` — held out: ${v.split}`}) : ""),
    el("dl", {class: "kv"}, figs.flatMap(([k, x, u]) => [el("dt", {text: k}), el("dd", {text: fmt(x, 4) + (u ? " " + u : "")})])),
    bands.length ? table(["band [Hz]", "lines", "error [dB]", "σ [dB]", "p", ""], bands) : "",
    (v.notes || []).length ? el("ul", {class: "hint"}, v.notes.map((n) => el("li", {text: n}))) : "");
}

function provenanceBlock(doc) {
  const p = doc.provenance || {};
  const range = p.time_range_ns ? `${when(new Date(p.time_range_ns[0] / 1e6).toISOString())} – ${when(new Date(p.time_range_ns[1] / 1e6).toISOString())}` : "—";
  return el("dl", {class: "kv", id: "provenance"},
    el("dt", {text: "log"}), el("dd", {id: "provenance-log"}, p.log_sha256 ? `sha256 ${p.log_sha256.slice(0, 16)}…` : "—"),
    el("dt", {text: "data"}), el("dd", {text: range}),
    el("dt", {text: "band"}), el("dd", {text: p.band_hz ? `${fmt(p.band_hz[0], 3)}–${fmt(p.band_hz[1], 3)} Hz` : "—"}),
    el("dt", {text: "method"}), el("dd", {text: p.method || "—"}),
    el("dt", {text: "selection"}), el("dd", {}, (p.selection || []).length ? el("ul", {}, p.selection.map((s) => el("li", {text: s}))) : "—"),
    el("dt", {text: "software"}), el("dd", {text: p.software || "—"}));
}

async function settled(promise) {
  try { return await promise; } catch (e) { return e; }
}

async function modelPage(id) {
  const [doc, frf] = await Promise.all([api(`/v1/models/${id}`), api(`/v1/models/${id}/frf?n=400`)]);
  const m = frfMatrix(frf);
  const f = m.f, fmin = f[0], fmax = f[f.length - 1];
  const {ins, outs} = channels(doc);
  const bode = el("div", {class: "bode-grid", id: "bode", style: `grid-template-columns: repeat(${ins.length}, 1fr)`});
  const status = el("p", {class: "hint", id: "overlays", text: "Loading the analytical model and the measured FRF…"});
  const modes = (doc.modes || []).filter((x) => x.kind !== "rigid").map((x) => x.frequency_hz);
  const title = [doc.antenna, doc.axis, doc.kind].filter(Boolean).join(" · ");
  app.replaceChildren(
    el("h1", {}, title || "model", el("span", {class: "muted", text: ` — ${id.slice(0, 8)}`})),
    el("div", {class: "toolbar"},
      el("a", {href: `/v1/models/${id}`, download: `model-${id}.json`, id: "download", text: "Download JSON"}),
      el("a", {href: `/compare?a=${id}`, text: "Compare with…"}),
      doc.antenna ? el("a", {href: axisPath(doc.antenna, doc.axis), text: "Trend of this axis"}) : "",
      el("span", {class: "muted", text: `${ins.map((c) => c.selector).join(", ")} → ${outs.map((c) => c.selector).join(", ")}, Ts = ${doc.sample_time_s} s`})),
    el("div", {class: "card"}, el("h2", {text: "Bode"}), status, bode,
       el("p", {class: "hint", text: "Drag across a chart to zoom, double-click to reset; the legend reads the values under the cursor. Dashed lines: the model's modes."})),
    el("div", {class: "cols"},
      el("div", {class: "card"}, el("h2", {text: "Modes"}), modesTable(doc),
         (doc.zeros || []).length ? el("details", {}, el("summary", {text: `anti-resonances (${doc.zeros.length})`}),
           table(["f [Hz]", "ζ", "element"], doc.zeros.map((z) => el("tr", {}, el("td", {class: "num", text: fmtHz(z.frequency_hz)}),
             el("td", {class: "num", text: fmt(z.damping, 3)}), el("td", {text: `${z.output}, ${z.input}`}))))) : ""),
      el("div", {class: "card"}, el("h2", {text: "Drive"}), driveTable(doc.drive))),
    el("div", {class: "cols"},
      el("div", {class: "card"}, el("h2", {text: "Validation"}), validationBlock(doc.validation)),
      el("div", {class: "card"}, el("h2", {text: "Provenance"}), provenanceBlock(doc))));
  const cellWidth = Math.max(340, (bode.clientWidth || app.clientWidth) / ins.length - 12);
  const draw = (extra) => {
    bode.replaceChildren();
    outs.forEach((o, i) => ins.forEach((c, j) => {
      const cell = el("div", {class: "chart", dataset: {element: `${i},${j}`}},
                      el("h3", {text: ins.length * outs.length > 1 ? `${c.selector} → ${o.selector}` : `${c.selector} → ${o.selector}`}));
      bode.append(cell);
      const traces = [{label: "model", f, h: m.H[i][j], color: "#1f5fa8"}].concat(extra(i, j));
      bodeCharts(cell, traces, {width: cellWidth, modes, sync: `bode-${i}-${j}`,
                                magLabel: o.unit && c.unit ? `|H| [dB ${o.unit}/${c.unit}]` : "|H| [dB]"});
    }));
  };
  draw(() => []);
  ready();
  // the overlays: after the first drawing, so that the page does not wait for the log to be read
  const [ref, meas] = await Promise.all([
    settled(api(`/v1/models/${id}/reference/frf?fmin=${fmin}&fmax=${fmax}&n=400`)),
    settled(api(`/v1/models/${id}/measured?n=800`))]);
  const notes = [];
  const refM = ref instanceof Error ? null : frfMatrix(ref);
  const measM = meas instanceof Error ? null : frfMatrix(meas);
  notes.push(refM ? `analytical: ${ref.source}` : `no analytical model (${ref.message})`);
  notes.push(measM ? `measured: ${meas.method}, log ${meas.log.slice(0, 8)}` : `no measured FRF (${meas.message})`);
  if (measM && meas.log) {
    app.querySelector("#provenance-log").prepend(el("a", {href: `/logs?log=${meas.log}`, text: meas.log}), " ");
  }
  draw((i, j) => {
    const out = [];
    if (refM && refM.H[i] && refM.H[i][j]) out.push({label: "analytical", f: refM.f, h: refM.H[i][j], color: "#7a7a7a", dash: [8, 5]});
    if (measM && measM.H[i] && measM.H[i][j]) {
      const lo = meas.band_hz[0], hi = meas.band_hz[1];
      const keep = measM.f.map((x) => x >= lo && x <= hi);
      const pick = (a) => a.filter((_, k) => keep[k]);
      out.push({label: "measured", f: pick(measM.f), h: {re: pick(measM.H[i][j].re), im: pick(measM.H[i][j].im)},
                color: "#e08e0b", points: true});
    }
    return out;
  });
  status.textContent = notes.join(" · ");
  document.body.dataset.overlays = "1";
}

// --- logs and jobs --------------------------------------------------------------------------

function uploadLog(file, bar, label) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", "/v1/logs");
    xhr.setRequestHeader("Content-Type", "application/octet-stream");
    xhr.setRequestHeader("X-Antid-Request", "1");
    xhr.upload.onprogress = (e) => {
      if (e.lengthComputable) { bar.max = e.total; bar.value = e.loaded; label.textContent = `${Math.round(100 * e.loaded / e.total)} %`; }
    };
    xhr.onload = () => {
      let data = null;
      try { data = JSON.parse(xhr.responseText); } catch (e) { /* not JSON */ }
      if (xhr.status === 401) { location.href = "/login?next=/logs"; return; }
      if (xhr.status >= 200 && xhr.status < 300) resolve(data);
      else reject(new ApiError(xhr.status, (data && data.detail) || `HTTP ${xhr.status}`));
    };
    xhr.onerror = () => reject(new ApiError(0, "the upload failed (connection lost)"));
    xhr.send(file);
  });
}

function logSummary(log) {
  const meta = log.metadata || {};
  return el("div", {id: "log-summary", dataset: {log: log.id}},
    el("dl", {class: "kv"},
      el("dt", {text: "log"}), el("dd", {text: `${log.filename || "(raw upload)"} — ${log.id}`}),
      el("dt", {text: "size"}), el("dd", {text: `${(log.size / 1e6).toFixed(2)} MB`}),
      el("dt", {text: "duration"}), el("dd", {text: log.duration_s === null ? "—" : `${fmt(log.duration_s, 4)} s`}),
      el("dt", {text: "antenna / axis"}), el("dd", {text: `${meta.antenna || "—"} / ${meta.axis || "—"}`}),
      el("dt", {text: "stored"}), el("dd", {text: log.stored || "—"})),
    table(["signal", "samples", "rate [Hz]", "gaps", "non-finite"], (log.signals || []).map((s) => el("tr", {},
      el("td", {text: s.selector}), el("td", {class: "num", text: s.samples}), el("td", {class: "num", text: fmt(s.rate_hz, 5)}),
      el("td", {class: "num", text: s.gaps ?? "—"}), el("td", {class: "num", text: s.nonfinite ?? "—"})))),
    (log.issues || []).length ? el("ul", {class: "error"}, log.issues.map((i) => el("li", {text: i}))) : "",
    Object.keys(meta).length ? el("details", {}, el("summary", {text: "antid.test metadata"}),
      el("dl", {class: "kv"}, Object.entries(meta).flatMap(([k, v]) => [el("dt", {text: k}), el("dd", {text: v})]))) : "");
}

function commaList(text) {   // "a, b" -> ["a", "b"]; a comma inside [NAME] is the name's (fieldlogs.parse_selectors)
  return (text || "").split(/,(?![^\[\]]*\])/).map((x) => x.trim()).filter(Boolean);
}

function identifyForm(log, designs, onJob) {
  const meta = log.metadata || {};
  const sels = [...new Set((log.signals || []).map((s) => s.selector).concat(log.channels.map((c) => c.topic)))];
  // several inputs and outputs (m × p): the metadata's comma lists preselected; Ctrl/Shift-click for more
  const select = (name, def) => {
    const want = new Set(commaList(def));
    return el("select", {name, id: `identify-${name}`, multiple: true, size: Math.min(Math.max(sels.length, 2), 6)},
      sels.map((s) => el("option", {value: s, selected: want.has(s), text: s})));
  };
  const input = select("input", meta.input), output = select("output", meta.output);
  const chosen = (sel) => {   // one selector as a string (as before), several as a list
    const v = [...sel.selectedOptions].map((o) => o.value);
    return v.length === 1 ? v[0] : v.length ? v : undefined;
  };
  const order = el("input", {type: "number", name: "order", id: "identify-order", min: 1, max: 40, placeholder: "auto (BIC)"});
  const holdout = el("input", {type: "number", name: "holdout", id: "identify-holdout", min: 0.05, max: 0.9, step: 0.05, value: 0.3});
  const noHoldout = el("input", {type: "checkbox", id: "identify-no-holdout"});
  // the drive fit is one input's and one output's: its design preselected only for a one-axis test
  const single = commaList(meta.input).length === 1 && commaList(meta.output).length === 1;
  const drive = el("select", {name: "drive", id: "identify-drive"}, el("option", {value: "", text: "none"}),
    designs.map((d) => el("option", {value: d, selected: single && meta.antenna === d, text: d})));
  const error = el("p", {class: "error", role: "alert"});
  const button = el("button", {type: "submit", class: "primary", id: "identify-start", text: "Identify"});
  const form = el("form", {id: "identify"},
    el("div", {class: "toolbar"}, el("label", {}, "input ", input), el("label", {}, "output ", output),
       el("label", {}, "order ", order), el("label", {}, "holdout ", holdout), el("label", {}, noHoldout, " none"),
       el("label", {}, "drive design ", drive), button), error);
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    error.textContent = "";
    const body = {input: chosen(input), output: chosen(output),
                  holdout: noHoldout.checked ? "none" : Number(holdout.value || 0.3)};
    if (order.value) body.order = Number(order.value);
    if (drive.value) body.drive = drive.value;
    button.disabled = true;
    try {
      const r = await api(`/v1/logs/${log.id}/identify`, {method: "POST", body});
      onJob(r.job);
    } catch (err) {
      error.textContent = err.message;
    } finally {
      button.disabled = false;
    }
  });
  return form;
}

function watchJob(jobId, box) {
  const bar = el("progress", {max: 1, value: 0, id: "job-progress"});
  const state = el("span", {id: "job-state", text: "queued"});
  const msg = el("span", {class: "muted", id: "job-message"});
  const out = el("div");
  box.prepend(el("div", {class: "card", dataset: {job: jobId}}, el("strong", {text: `Job ${jobId.slice(0, 8)}: `}), state, " ", msg, bar, out));
  const poll = async () => {
    let j;
    try { j = await api(`/v1/jobs/${jobId}`); } catch (e) { msg.textContent = e.message; setTimeout(poll, 1000); return; }
    bar.value = j.progress;
    state.textContent = j.state;
    msg.textContent = j.message || "";
    if (j.state === "done") {
      out.replaceChildren(el("a", {href: `/models/${j.model}`, id: "open-model", class: "primary", text: "Open the model →"}));
      document.body.dataset.job = "done";
    } else if (j.state === "failed") {
      out.replaceChildren(el("p", {class: "error", role: "alert", text: j.error || "failed"}));
      document.body.dataset.job = "failed";
    } else {
      setTimeout(poll, 300);
    }
  };
  poll();
}

async function logsPage() {
  const [logs, fleet, designs] = await Promise.all([api("/v1/logs?limit=1000"), api("/v1/antennas"), api("/v1/designs")]);
  const byLog = {};
  for (const a of fleet.axes) for (const m of a.history) (byLog[m.log] = byLog[m.log] || []).push(m);
  const fileInput = el("input", {type: "file", id: "log-file", accept: ".mcap,application/octet-stream", hidden: true});
  const bar = el("progress", {max: 1, value: 0, id: "upload-progress"});
  const pct = el("span", {class: "muted", id: "upload-percent"});
  const upError = el("p", {class: "error", role: "alert", id: "upload-error"});
  const drop = el("div", {class: "drop", id: "drop", tabindex: 0, role: "button"},
    el("strong", {text: "Drop an MCAP field log here"}), " or click to choose one", el("div", {}, bar, pct), upError);
  const selected = el("div", {id: "selected"});
  const jobs = el("div", {id: "jobs"});
  const select = (log) => {
    selected.replaceChildren(el("div", {class: "card"}, el("h2", {text: "Log"}), logSummary(log),
      el("h2", {text: "Identify"}), identifyForm(log, designs.designs, (job) => watchJob(job, jobs)), jobs));
  };
  const upload = async (file) => {
    if (!file) return;
    upError.textContent = "";
    bar.value = 0;
    pct.textContent = `uploading ${file.name}…`;
    try {
      const log = await uploadLog(file, bar, pct);
      log.filename = log.filename || file.name;
      pct.textContent = `stored as ${log.id}`;
      select(log);
      document.body.dataset.uploaded = log.id;
    } catch (err) {
      upError.textContent = err.message;
    }
  };
  drop.addEventListener("click", () => fileInput.click());
  drop.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") fileInput.click(); });
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => { e.preventDefault(); drop.classList.remove("over"); upload(e.dataTransfer.files[0]); });
  fileInput.addEventListener("change", () => upload(fileInput.files[0]));
  const rows = logs.slice().reverse().map((log) => el("tr", {dataset: {log: log.id}},
    el("td", {}, el("a", {href: `/logs?log=${log.id}`, onclick: (e) => { e.preventDefault(); history.replaceState(null, "", `/logs?log=${log.id}`); api(`/v1/logs/${log.id}`).then(select).catch(fail); }, text: log.filename || log.id.slice(0, 12)})),
    el("td", {text: `${(log.metadata || {}).antenna || "—"} / ${(log.metadata || {}).axis || "—"}`}),
    el("td", {class: "num", text: log.duration_s === null ? "—" : fmt(log.duration_s, 4)}),
    el("td", {text: when(log.created_at)}),
    el("td", {}, (byLog[log.id] || []).map((m) => el("a", {href: `/models/${m.model}`, class: "badge", text: m.model.slice(0, 8)})))));
  app.replaceChildren(el("h1", {text: "Logs & jobs"}), drop, fileInput, selected,
    el("h2", {text: `Stored logs (${logs.length})`}),
    logs.length ? table(["log", "antenna / axis", "duration [s]", "stored", "models"], rows, {id: "logs"}) : el("p", {class: "muted", text: "none yet"}));
  const want = new URLSearchParams(location.search).get("log");
  if (want) select(await api(`/v1/logs/${want}`));
  ready();
}

// --- compare --------------------------------------------------------------------------------

async function frfOf(ref, q) {
  return ref.startsWith("design:") ? api(`/v1/designs/${enc(ref.slice(7))}/frf?${q}`) : api(`/v1/models/${ref}/frf?${q}`);
}

function sideLabel(s) {
  return s.design ? `design ${s.design} (analytical)` : `${s.antenna || "?"} · ${s.axis || "?"} · ${s.kind} · ${day(s.time)} · ${s.model.slice(0, 8)}`;
}

async function comparePicker(a, b) {
  const [fleet, designs] = await Promise.all([api("/v1/antennas"), api("/v1/designs")]);
  const opts = (def) => [el("option", {value: "", text: "—"})].concat(
    fleet.axes.map((x) => el("optgroup", {label: `${x.antenna ?? "(unnamed)"} · ${x.axis ?? "—"}`},
      x.history.slice().reverse().map((m) => el("option", {value: m.model, selected: m.model === def,
                                                           text: `${day(m.time)} · ${m.kind} · ${m.model.slice(0, 8)}`})))),
    el("optgroup", {label: "designs (analytical)"},
       designs.designs.map((d) => el("option", {value: `design:${d}`, selected: `design:${d}` === def, text: `design ${d}`}))));
  const sa = el("select", {name: "a", id: "compare-a"}, opts(a)), sb = el("select", {name: "b", id: "compare-b"}, opts(b));
  return el("form", {method: "get", action: "/compare", class: "toolbar", id: "compare-form"},
    el("label", {}, "A ", sa), el("label", {}, "B ", sb), el("button", {type: "submit", class: "primary", text: "Compare"}));
}

async function comparePage() {
  const q = new URLSearchParams(location.search);
  const a = q.get("a") || "", b = q.get("b") || "";
  if (!a || !b) {
    const picker = await comparePicker(a, b);
    app.replaceChildren(el("h1", {text: "Compare two models"}), el("div", {class: "card"}, picker,
      el("p", {class: "hint", text: "Two models of one axis (this year's and last year's), or a model and its design."})));
    ready();
    return;
  }
  const [cmp, fra, frb, picker] = await Promise.all([api(`/v1/compare?a=${enc(a)}&b=${enc(b)}`), frfOf(a, "n=400"),
                                                    frfOf(b, "n=400"), comparePicker(a, b)]);
  const fa = frfMatrix(fra), fb = frfMatrix(frb), f = fa.f;
  const rows = cmp.modes.map((r, k) => el("tr", {class: r.changed ? "flagged" : null, dataset: {row: k}},
    el("td", {class: "num", "data-value": r.a ? r.a.frequency_hz : "", text: r.a ? fmtHz(r.a.frequency_hz) : "—"}),
    el("td", {class: "num", text: r.a ? fmt(r.a.damping, 4) : "—"}),
    el("td", {class: "num", "data-value": r.b ? r.b.frequency_hz : "", text: r.b ? fmtHz(r.b.frequency_hz) : "—"}),
    el("td", {class: "num", text: r.b ? fmt(r.b.damping, 4) : "—"}),
    el("td", {class: "num delta-hz", text: r.delta_hz === null ? "—" : (r.delta_hz >= 0 ? "+" : "") + r.delta_hz.toFixed(4)}),
    el("td", {class: "num", text: fmtPct(r.delta_percent)}),
    el("td", {class: "num", text: r.delta_damping === null ? "—" : (r.delta_damping >= 0 ? "+" : "") + r.delta_damping.toFixed(4)}),
    el("td", {}, r.changed ? el("span", {class: "badge bad", text: "beyond the intervals"}) : !r.a || !r.b ? el("span", {class: "badge warn", text: "unmatched"}) : "")));
  const drive = cmp.drive.map((d) => el("tr", {class: d.changed ? "flagged" : null},
    el("td", {text: d.name}), el("td", {class: "num", text: d.a ? fmt(d.a.value, 5) : "—"}),
    el("td", {class: "num", text: d.b ? fmt(d.b.value, 5) : "—"}), el("td", {class: "num", text: fmtPct(d.delta_percent)}),
    el("td", {}, d.changed ? el("span", {class: "badge bad", text: "beyond the intervals"}) : "")));
  const bode = el("div", {class: "chart", id: "compare-bode"});
  app.replaceChildren(el("h1", {text: "Compare"}), el("div", {class: "card"}, picker,
    el("p", {}, el("strong", {text: "A: "}), cmp.a.model ? el("a", {href: `/models/${cmp.a.model}`, text: sideLabel(cmp.a)}) : sideLabel(cmp.a)),
    el("p", {}, el("strong", {text: "B: "}), cmp.b.model ? el("a", {href: `/models/${cmp.b.model}`, text: sideLabel(cmp.b)}) : sideLabel(cmp.b))),
    el("div", {class: "card"}, el("h2", {text: "Bode"}), bode),
    el("div", {class: "cols"},
      el("div", {class: "card"}, el("h2", {text: "Modes"}), el("p", {class: "hint", text: `${cmp.rule}; Δ = B − A.`}),
         table(["A f [Hz]", "A ζ", "B f [Hz]", "B ζ", "Δf [Hz]", "Δf %", "Δζ", ""], rows, {id: "compare-modes"})),
      el("div", {class: "card"}, el("h2", {text: "Drive"}),
         drive.length ? table(["parameter", "A", "B", "Δ %", ""], drive, {id: "compare-drive"}) : el("p", {class: "muted", text: "No drive fit on either."}))));
  const modes = cmp.modes.flatMap((r) => [r.a, r.b]).filter(Boolean).map((m) => m.frequency_hz);
  bodeCharts(bode, [{label: "A", f, h: fa.H[0][0], color: "#1f5fa8"},
                    {label: "B", f: fb.f, h: fb.H[0][0], color: "#d1495b", dash: cmp.b.design ? [8, 5] : undefined}],
             {modes, sync: "compare"});
  ready();
}

// --- routing --------------------------------------------------------------------------------

const ROUTES = [
  [/^\/$/, () => fleetPage(), "fleet"],
  [/^\/axes\/([^/]+)\/([^/]+)$/, (m) => trendPage(decodeURIComponent(m[1]), decodeURIComponent(m[2])), "fleet"],
  [/^\/models\/([^/]+)$/, (m) => modelPage(m[1]), null],
  [/^\/logs$/, () => logsPage(), "logs"],
  [/^\/compare$/, () => comparePage(), "compare"],
];

function route() {
  for (const [re, page, nav] of ROUTES) {
    const m = location.pathname.match(re);
    if (!m) continue;
    for (const a of document.querySelectorAll("header nav a")) a.classList.toggle("active", a.dataset.nav === nav);
    return page(m).catch(fail);
  }
  fail(new Error(`no page at ${location.pathname}`));
}

route();
