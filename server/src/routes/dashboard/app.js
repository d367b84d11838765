// The vbi dashboard: reads the JSON API as any client does (docs/service.md §2) and shows the
// studies, one study's progress, results, plots, export choices, batches and workers (a page at
// a time), and a submit form.
// The client token, when the server asks for one (401), is kept in this tab's session storage
// and sent as a bearer token; it never goes into a URL or the console.
"use strict";

const TOKEN_KEY = "vbi-client-token";
const REFRESH_MS = 1500;
let current = null; // { view, id, lastState, ticks }

// ---- the API -------------------------------------------------------------------------------

class Unauthorised extends Error {}

async function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {});
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (token) headers["Authorization"] = "Bearer " + token;
  const answer = await fetch(path, Object.assign({}, options, { headers, cache: "no-store" }));
  if (answer.status === 401) {
    askToken(token ? "The server refused this token: give the client token." :
      "This server asks for a client token.");
    throw new Unauthorised();
  }
  return answer;
}

// The problem document of a failed answer, or a stand-in naming the status.
async function problem(answer) {
  try {
    return await answer.json();
  } catch (_) {
    return { status: answer.status, detail: `the server answered ${answer.status}` };
  }
}

// ---- small DOM helpers (text only: nothing from the server is parsed as HTML) ---------------

const $ = (id) => document.getElementById(id);

function el(tag, attributes, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes || {})) {
    if (key === "class") node.className = value;
    else if (key.startsWith("data-")) node.setAttribute(key, value);
    else node[key] = value;
  }
  for (const child of children) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : String(child));
  }
  return node;
}

function fill(tbody, rows) {
  tbody.replaceChildren(...rows);
}

function number(x, digits = 3) {
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  // Large values (rates of thousands of runs per second) in full, grouped by thousands.
  if (Math.abs(x) >= 10 ** digits) return Math.round(x).toLocaleString("en");
  return Number(x).toPrecision(digits);
}

function duration(seconds) {
  if (seconds === null || seconds === undefined) return "–";
  const s = Math.round(seconds);
  if (s < 60) return `${s} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${String(s % 60).padStart(2, "0")} s`;
  return `${Math.floor(s / 3600)} h ${String(Math.floor((s % 3600) / 60)).padStart(2, "0")} min`;
}

// An RFC 3339 stamp in the reader's local time zone, the stamp itself as its tooltip.
function localTime(stamp) {
  if (!stamp) return "–";
  const t = new Date(stamp);
  if (Number.isNaN(t.getTime())) return stamp;
  return el("time", { dateTime: stamp, title: stamp }, t.toLocaleString());
}

function stateBadge(state) {
  return el("span", { class: `state state-${state}`, "data-state": state }, state);
}

function bar(percent) {
  const fillNode = el("div", { class: "fill" });
  fillNode.style.width = `${Math.max(0, Math.min(100, percent))}%`;
  return el("div", { class: "bar" }, fillNode);
}

function kindOf(definition) {
  return definition && definition.model && definition.model.kind ? definition.model.kind : "";
}

// ---- the token panel -------------------------------------------------------------------------

function askToken(reason) {
  $("token-reason").textContent = reason;
  $("token-panel").hidden = false;
  $("token-input").focus();
}

function showTokenState() {
  $("token-state").textContent = sessionStorage.getItem(TOKEN_KEY) ? "client token set" : "";
}

// ---- the list of studies -----------------------------------------------------------------

async function renderList() {
  const answer = await api("/v1/studies?view=full");
  if (!answer.ok) {
    $("list-message").textContent = (await problem(answer)).detail;
    return;
  }
  const list = await answer.json();
  $("list-message").textContent = list.studies.length ? "" :
    "No studies yet: submit one with the form or POST /v1/studies.";
  fill($("studies").tBodies[0], list.studies.map((s) => {
    const p = s.progress;
    return el("tr", { "data-study-id": s.id, "data-state": s.state },
      el("td", {}, el("a", { href: `#/study/${s.id}`, class: "study-link" }, s.name)),
      el("td", {}, kindOf(s.definition)),
      el("td", {}, stateBadge(s.state)),
      el("td", { class: "progress" }, bar(p.percent), " ",
        el("span", { class: "percent", "data-runs-done": p.runs_done }, `${p.percent.toFixed(1)} %`)),
      el("td", { class: "num" }, `${p.runs_done} / ${p.runs_total}`),
      el("td", { class: "num" }, `${number(p.runs_per_second)} runs/s`),
      el("td", { class: "num eta" }, duration(p.eta_seconds)),
      el("td", {}, localTime(s.created_at)));
  }));
}

// ---- one study ---------------------------------------------------------------------------

async function renderStudy(id) {
  const answer = await api(`/v1/studies/${encodeURIComponent(id)}`);
  if (!answer.ok) {
    $("study-message").textContent = (await problem(answer)).detail;
    return;
  }
  const s = await answer.json();
  const p = s.progress;
  $("study-message").textContent = "";
  $("study-name").textContent = s.name;
  $("study-state").replaceChildren(stateBadge(s.state));
  $("study-bar").style.width = `${p.percent}%`;
  $("study-progress").textContent =
    `${p.percent.toFixed(1)} % · ${p.runs_done} / ${p.runs_total} runs · ` +
    `${number(p.runs_per_second)} runs/s · ETA ${duration(p.eta_seconds)}`;
  $("study-times").replaceChildren("created ", localTime(s.created_at),
    ...(s.started_at ? [" · started ", localTime(s.started_at)] : []),
    ...(s.finished_at ? [" · finished ", localTime(s.finished_at)] : []));
  $("study-target").textContent = targetLine(s.target);
  $("study-error").textContent = s.error || "";
  const finished = ["succeeded", "failed", "cancelled"].includes(s.state);
  $("cancel").disabled = finished || s.state === "cancelling";
  $("definition").textContent = JSON.stringify(s.definition, null, 2);
  const b = p.batches;
  fill($("batches").tBodies[0], [el("tr", {},
    ...[b.queued, b.leased, b.done, b.failed, b.cancelled, p.active_workers]
      .map((v) => el("td", { class: "num" }, v)))]);
  await renderWorkers();
  // Results and plots: again whenever the state changes, and every few refreshes while running
  // (partial results).
  const changed = !current.lastState || current.lastState !== s.state;
  current.ticks = (current.ticks || 0) + 1;
  if (changed || (!finished && current.ticks % 5 === 0)) {
    current.lastState = s.state;
    await renderResults(id);
    await renderPlots(id);
    await renderExports(id);
  }
}

// A target study's progress in one line (docs/statistics.md §4.3): where it stands or which way
// it stopped, its widest named index's honest half-width at the last checkpoint, and the runs
// projected to the target; empty for a fixed study.
function targetLine(t) {
  if (!t) return "";
  const where = {
    running: `running toward ${t.phase_sets} phase sets`,
    target_met: `met at ${t.phase_sets} phase sets`,
    budget_spent: `budget spent at ${t.phase_sets} phase sets`,
  }[t.state] || t.state;
  const parts = [`Target ±${t.half_width}: ${where}`];
  const widest = (t.indices || []).reduce((a, b) => (!a || b.half_width > a.half_width ? b : a), null);
  if (widest) {
    parts.push(`widest ${widest.index} of ${widest.group} (${widest.output}) ` +
      `${widest.value.toFixed(3)} ± ${widest.half_width.toFixed(3)}`);
  }
  if (t.projected_runs != null) {
    parts.push(`projected ${t.projected_runs} runs (${t.projected_phase_sets} phase sets) to the target`);
  }
  return parts.join(" · ");
}

// The workers table holds one page of `GET /v1/workers` at a time (docs/service.md §3.9): the
// first page is read again at each refresh; "More workers" appends the next page, and from then
// on the table holds still (a snapshot) until "First page only" takes it back to the live first
// page, so a refresh never reads more than one page however many workers there are.
const WORKER_PAGE = 100;
// How often, in refreshes, the count of workers seen recently is read from `/metrics`.
const METRICS_EVERY = 5;
let workerView = { rows: [], next: null, pages: 0, recent: null, ticks: 0 };

function workersPath(token) {
  return `/v1/workers?page_size=${WORKER_PAGE}` +
    (token ? `&page_token=${encodeURIComponent(token)}` : "");
}

async function renderWorkers() {
  if (workerView.pages > 1) return;
  if (workerView.recent === null || workerView.ticks % METRICS_EVERY === 0) await readWorkerCount();
  workerView.ticks += 1;
  const answer = await api(workersPath(null));
  if (!answer.ok || workerView.pages > 1) return;
  const list = await answer.json();
  if (workerView.pages > 1) return;
  Object.assign(workerView, { rows: list.workers, next: list.next_page_token || null, pages: 1 });
  drawWorkers();
}

// `vbi_workers_recent` of `/metrics`: the workers seen in the last minute, counted by the
// server without listing them; `null` when the metrics cannot be read.
async function readWorkerCount() {
  const answer = await api("/metrics");
  const found = answer.ok ? (await answer.text()).match(/^vbi_workers_recent (\d+)$/m) : null;
  workerView.recent = found ? Number(found[1]) : null;
}

async function moreWorkers() {
  const token = workerView.next;
  if (!token) return;
  const answer = await api(workersPath(token));
  if (!answer.ok) {
    $("workers-shown").textContent = (await problem(answer)).detail;
    return;
  }
  const list = await answer.json();
  if (workerView.next !== token) return;
  workerView.rows = workerView.rows.concat(list.workers);
  workerView.next = list.next_page_token || null;
  workerView.pages += 1;
  drawWorkers();
}

function drawWorkers() {
  const v = workerView;
  fill($("workers").tBodies[0], v.rows.map((w) => el("tr", { "data-worker": w.worker },
    el("td", {}, w.worker), el("td", {}, localTime(w.last_seen)),
    el("td", { class: "num" }, w.batches_done),
    el("td", { class: "num" }, number(w.runs_per_second)),
    el("td", {}, w.quarantined || ""))));
  const shown = $("workers-shown");
  shown.dataset.shown = v.rows.length;
  shown.dataset.more = v.next ? "true" : "false";
  const parts = [`Showing ${v.rows.length} worker${v.rows.length === 1 ? "" : "s"}, most recently seen first`];
  parts.push(v.next ? "more exist" : "no more");
  if (v.pages > 1) parts.push(`${v.pages} pages held still: "First page only" refreshes again`);
  shown.textContent = parts.join(" · ");
  const recent = $("workers-recent");
  recent.dataset.recent = v.recent === null ? "" : v.recent;
  recent.textContent = v.recent === null ? "" : `${v.recent} seen in the last minute (vbi_workers_recent of /metrics)`;
  $("workers-more").hidden = !v.next;
  $("workers-first").hidden = v.pages <= 1;
}

// ---- the export ----------------------------------------------------------------------------

// The export's choices as the API offers them (docs/service.md §2): every input, one column per
// group, or none; JSON or CSV.
const EXPORT_INPUTS = [
  ["all", "every input of every run"],
  ["groups", "one column per group"],
  ["none", "the outputs alone (with the problem, all SALib's analyze needs)"],
];
const EXPORT_FORMATS = ["json", "csv"];

function exportPath(id, inputs, format) {
  return `/v1/studies/${encodeURIComponent(id)}/export?inputs=${inputs}&format=${format}`;
}

// A size in bytes in SI units, three significant digits (999 B, 1.23 kB, 846 MB).
function bytes(n) {
  const units = ["B", "kB", "MB", "GB", "TB"];
  let v = n;
  let u = 0;
  while (v >= 999.5 && u < units.length - 1) {
    v /= 1000;
    u += 1;
  }
  return u === 0 ? `${n} B` : `${v.toPrecision(3)} ${units[u]}`;
}

// One link per choice, each with its size estimated by a `HEAD` request
// (`Vbi-Export-Size-Estimate`, bytes before compression) before anything is downloaded.
async function renderExports(id) {
  const choices = EXPORT_INPUTS.flatMap(([inputs]) => EXPORT_FORMATS.map((format) => ({ inputs, format })));
  const answers = await Promise.all(choices.map((c) => api(exportPath(id, c.inputs, c.format), { method: "HEAD" })));
  if (current.id !== id) return;
  const failed = answers.find((a) => !a.ok);
  $("export-message").textContent = failed ? `No export: the server answered ${failed.status}` +
    (failed.status === 409 ? " (this study's outputs do not make one)" : "") : "";
  $("exports").hidden = answers.every((a) => !a.ok);
  const size = new Map(choices.map((c, i) => [`${c.inputs}.${c.format}`,
    answers[i].ok ? answers[i].headers.get("Vbi-Export-Size-Estimate") : null]));
  fill($("exports").tBodies[0], EXPORT_INPUTS.map(([inputs, words]) => el("tr", { "data-inputs": inputs },
    el("td", {}, el("code", {}, `inputs=${inputs}`), ": ", words),
    ...EXPORT_FORMATS.map((format) => {
      const estimate = size.get(`${inputs}.${format}`);
      const link = el("a", { href: exportPath(id, inputs, format), class: "export",
        download: `study-${id}-salib-${inputs}.${format}`, "data-inputs": inputs, "data-format": format },
      `Download ${format.toUpperCase()}`);
      link.addEventListener("click", (event) => {
        // A bearer token cannot ride on a plain link: with one, the script fetches the export.
        if (!sessionStorage.getItem(TOKEN_KEY)) return;
        event.preventDefault();
        download(link.getAttribute("href"), link.download);
      });
      return el("td", {}, link, " ", estimate === null ? "–" :
        el("span", { class: "size", "data-bytes": estimate, title: `${estimate} bytes before compression` },
          `≈ ${bytes(Number(estimate))}`));
    }))));
}

async function renderResults(id) {
  const answer = await api(`/v1/studies/${encodeURIComponent(id)}/results`);
  const box = $("results");
  if (!answer.ok) {
    $("results-message").textContent = (await problem(answer)).detail;
    box.replaceChildren();
    return;
  }
  const r = await answer.json();
  $("results-message").textContent = r.partial ? "Partial results: the study is still running." : "";
  box.replaceChildren(...resultWarnings(r), ...resultTables(r));
}

// Every warning of a results document as a list: the convergence check's advice (or why it did
// not run), the document's own warnings and each variant's.
function resultWarnings(r) {
  const words = (w) => typeof w === "string" ? w : (w.advice || w.message || w.detail || JSON.stringify(w));
  const items = [];
  const c = r.convergence || {};
  for (const w of c.warnings || []) items.push(`convergence: ${words(w)}`);
  if (c.status === "not_checked") items.push(`convergence check not run: ${c.reason}`);
  for (const w of r.warnings || []) items.push(words(w));
  for (const v of r.variants || []) {
    for (const w of (v.results && v.results.warnings) || []) items.push(`${v.field} = ${v.value}: ${words(w)}`);
  }
  if (!items.length) return [];
  return [el("ul", { class: "warnings" }, ...items.map((w) => el("li", { class: "warning" }, w)))];
}

// The tables of a results document: Sobol' indices per output (per variant for a study of
// variants), or a sweep's critical ratios with the critical speeds on its bridges.
function resultTables(r) {
  const tables = [];
  if (Array.isArray(r.variants) && r.variants.length) {
    for (const v of r.variants) {
      tables.push(el("h4", { class: "variant" }, `${v.field} = ${v.value}`));
      tables.push(...indexTables(v.results || {}, `${v.field}=${v.value}`));
    }
  } else if (r.kind === "speed_sweep") {
    tables.push(...sweepTables(r));
  } else {
    tables.push(...indexTables(r, ""));
  }
  if (!tables.length) tables.push(el("p", {}, "No indices yet: no phase set is complete."));
  return tables;
}

// One table of indices per output: S1 and ST with their intervals, then, when the document
// has them, the within-set intervals and the spread over the phase sets.
function indexTables(r, variant) {
  const level = `${Math.round((r.conf_level || 0.95) * 100)} %`;
  const out = [];
  for (const [name, output] of Object.entries(r.outputs || {})) {
    if (!Array.isArray(output.groups)) continue;
    const groups = output.groups;
    const within = groups.some((g) => g.S1_conf_within !== undefined);
    const spread = groups.some((g) => g.S1_spread !== undefined);
    const columns = [["Group", (g) => g.name, false], ["S1", (g) => number(g.S1), true],
      [within ? "± S1 (over roads)" : "± S1", (g) => number(g.S1_conf, 2), true],
      ["ST", (g) => number(g.ST), true],
      [within ? "± ST (over roads)" : "± ST", (g) => number(g.ST_conf, 2), true]];
    if (within) {
      columns.push(["± S1 (within a road)", (g) => number(g.S1_conf_within, 2), true],
        ["± ST (within a road)", (g) => number(g.ST_conf_within, 2), true]);
    }
    if (spread) {
      const range = (s) => s ? `${number(s.min)} … ${number(s.max)}` : "–";
      columns.push(["S1 over phase sets (min … max)", (g) => range(g.S1_spread), true],
        ["ST over phase sets (min … max)", (g) => range(g.ST_spread), true]);
    }
    out.push(el("h4", {}, `${name}: Sobol' indices (mean over phase sets, ${level} intervals)`));
    out.push(el("table", { class: "indices", "data-output": name, "data-variant": variant },
      el("thead", {}, el("tr", {}, ...columns.map(([h]) => el("th", {}, h)))),
      el("tbody", {}, ...groups.map((g) => el("tr", {},
        ...columns.map(([, cell, num]) => el("td", num ? { class: "num" } : {}, cell(g))))))));
  }
  if (out.length && r.intervals) {
    const described = typeof r.intervals === "string" ? [r.intervals] :
      Object.entries(r.intervals).map(([k, v]) => `${k}: ${typeof v === "string" ? v : JSON.stringify(v)}`);
    out.push(el("ul", { class: "legend" }, ...described.map((d) => el("li", {}, d))));
  }
  return out;
}

// A sweep's critical ratios FR_c = omega_s / omega_b, the first frequencies f_b of the bridges
// on each ridge (Hz) and their critical speeds v_c = FR_c omega_b L / pi (m/s).
function sweepTables(r) {
  const out = [];
  const span = r.span;
  for (const [name, output] of Object.entries(r.outputs || {})) {
    const ratios = output.critical_ratios || [];
    out.push(el("h4", {}, `${name}: ${(output.grid || []).length} grid points, ` +
      `${(output.maxima || []).length} local maxima`));
    if (!ratios.length) continue;
    const hz = (w) => w / (2 * Math.PI);
    const speed = (c, w) => c.slope * w * span / Math.PI;
    out.push(el("table", { class: "ratios", "data-output": name },
      el("thead", {}, el("tr", {}, el("th", {}, "Critical ratio FR_c = ω_s / ω_b"),
        el("th", {}, "Maxima on it"), el("th", {}, "Bridges on it: f_b (Hz)"),
        el("th", {}, `Critical speeds v_c (m/s), L = ${span} m`),
        el("th", {}, "v_c per Hz of f_b (m/s per Hz)"))),
      el("tbody", {}, ...ratios.map((c) => {
        const [lo, hi] = c.omega_b_range || [NaN, NaN];
        return el("tr", {},
          el("td", { class: "num" }, number(c.slope, 4)), el("td", { class: "num" }, c.maxima),
          el("td", { class: "num" }, `${number(hz(lo))} – ${number(hz(hi))}`),
          el("td", { class: "num", "data-speeds": "" }, `${number(speed(c, lo))} – ${number(speed(c, hi))}`),
          el("td", { class: "num" }, number(2 * c.slope * span)));
      }))));
  }
  return out;
}

async function renderPlots(id) {
  const answer = await api(`/v1/studies/${encodeURIComponent(id)}/plots`);
  const box = $("plots");
  if (!answer.ok) {
    $("plots-message").textContent = (await problem(answer)).detail;
    return;
  }
  const list = await answer.json();
  $("plots-message").textContent = list.plots.length ? (list.partial ? "Partial: drawn from the runs so far." : "") :
    "This study has no plots.";
  const images = [];
  for (const plot of list.plots) {
    const svg = await api(plot.href);
    if (!svg.ok) continue;
    const url = URL.createObjectURL(await svg.blob());
    // Each picture as wide as the page; a click opens it alone, at any zoom.
    images.push(el("figure", {}, el("a", { href: url, target: "_blank", title: `${plot.name}: open alone` },
      el("img", { src: url, alt: plot.name, "data-plot": plot.name })),
      el("figcaption", {}, plot.name)));
  }
  for (const old of box.querySelectorAll("img")) URL.revokeObjectURL(old.src);
  box.replaceChildren(...images);
}

async function download(path, filename) {
  const answer = await api(path);
  if (!answer.ok) {
    $("study-message").textContent = (await problem(answer)).detail;
    return;
  }
  const url = URL.createObjectURL(await answer.blob());
  const link = el("a", { href: url, download: filename });
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// ---- the submit form ---------------------------------------------------------------------

// Every leaf of a JSON document as [path, value], paths written as the server names fields
// (`model.kind`, `outputs[0]`).
function leaves(value, path = "", out = []) {
  if (Array.isArray(value) && value.length && value.some((v) => v !== null && typeof v === "object")) {
    value.forEach((v, i) => leaves(v, `${path}[${i}]`, out));
  } else if (value !== null && typeof value === "object" && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) leaves(v, path ? `${path}.${k}` : k, out);
  } else {
    out.push([path, value]);
  }
  return out;
}

function setAt(doc, path, value) {
  const keys = path.match(/[^.[\]]+/g) || [];
  let node = doc;
  keys.slice(0, -1).forEach((k, i) => {
    if (node[k] === undefined || node[k] === null || typeof node[k] !== "object") {
      node[k] = /^\d+$/.test(keys[i + 1]) ? [] : {};
    }
    node = node[k];
  });
  if (keys.length) node[keys[keys.length - 1]] = value;
}

// The table of fields with the server's errors beside them; edits go back into the document.
function showFieldErrors(errors) {
  let doc = null;
  try { doc = JSON.parse($("document").value); } catch (_) { /* not JSON: no field rows */ }
  const byField = new Map();
  for (const e of errors) {
    if (!byField.has(e.field)) byField.set(e.field, []);
    byField.get(e.field).push(e.message);
  }
  const rows = [];
  const seen = new Set();
  const row = (field, value, present) => {
    const messages = byField.get(field) || [];
    const input = el("input", { type: "text", value: present ? JSON.stringify(value) : "",
      placeholder: present ? "" : "(missing)", "data-field": field });
    input.addEventListener("change", () => {
      let v = input.value;
      try { v = JSON.parse(v); } catch (_) { /* a bare string */ }
      let d = {};
      try { d = JSON.parse($("document").value); } catch (_) { /* start afresh */ }
      setAt(d, field, v);
      $("document").value = JSON.stringify(d, null, 2);
    });
    rows.push(el("tr", { class: messages.length ? "has-error" : "", "data-field": field },
      el("td", {}, el("code", {}, field || "(document)")), el("td", {}, input),
      el("td", { class: "field-error", "data-field": field }, messages.join("; "))));
    seen.add(field);
  };
  // The fields with errors first, then the rest of the document.
  const all = doc && typeof doc === "object" ? leaves(doc) : [];
  const values = new Map(all);
  for (const field of byField.keys()) row(field, values.get(field), values.has(field));
  for (const [field, value] of all) if (!seen.has(field)) row(field, value, true);
  fill($("fields").tBodies[0], rows);
}

async function submit() {
  $("submit-message").textContent = "Submitting…";
  let answer;
  try {
    answer = await api("/v1/studies", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: $("document").value,
    });
  } catch (e) {
    $("submit-message").textContent = e instanceof Unauthorised ?
      "Give the client token above, then submit again." : String(e);
    return;
  }
  if (answer.ok) {
    const study = await answer.json();
    $("submit-message").textContent = "";
    fill($("fields").tBodies[0], []);
    location.hash = `#/study/${study.id}`;
    return;
  }
  const p = await problem(answer);
  $("submit-message").textContent = `${p.title || "Refused"}: ${p.detail}`;
  showFieldErrors(p.errors || []);
}

// ---- routing and refresh -----------------------------------------------------------------

function route() {
  const hash = location.hash || "#/";
  const study = hash.match(/^#\/study\/([0-9a-fA-F-]+)$/);
  for (const v of ["view-list", "view-study", "view-submit"]) $(v).hidden = true;
  if (study) {
    if (!current || current.id !== study[1]) {
      $("plots").replaceChildren();
      $("results").replaceChildren();
    }
    current = { view: "study", id: study[1] };
    workerView = { rows: [], next: null, pages: 0, recent: null, ticks: 0 };
    $("view-study").hidden = false;
  } else if (hash === "#/submit") {
    current = { view: "submit" };
    $("view-submit").hidden = false;
  } else {
    current = { view: "list" };
    $("view-list").hidden = false;
  }
  refresh();
}

let busy = false;
async function refresh() {
  if (busy) return;
  busy = true;
  try {
    if (current.view === "list") await renderList();
    else if (current.view === "study") await renderStudy(current.id);
  } catch (e) {
    if (!(e instanceof Unauthorised)) {
      const target = current.view === "study" ? "study-message" : "list-message";
      const node = $(target);
      if (node) node.textContent = `Cannot reach the server: ${e.message}`;
    }
  } finally {
    busy = false;
  }
}

function start() {
  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const token = $("token-input").value.trim();
    if (token) sessionStorage.setItem(TOKEN_KEY, token);
    else sessionStorage.removeItem(TOKEN_KEY);
    $("token-input").value = "";
    $("token-panel").hidden = true;
    showTokenState();
    if (current) current.lastState = null;
    refresh();
  });
  $("cancel").addEventListener("click", async () => {
    const answer = await api(`/v1/studies/${encodeURIComponent(current.id)}/cancel`, { method: "POST" });
    if (!answer.ok) $("study-message").textContent = (await problem(answer)).detail;
    refresh();
  });
  $("download-results").addEventListener("click", () =>
    download(`/v1/studies/${encodeURIComponent(current.id)}/results`, `study-${current.id}-results.json`));
  $("workers-more").addEventListener("click", moreWorkers);
  $("workers-first").addEventListener("click", () => {
    workerView.pages = 0;
    refresh();
  });
  $("submit").addEventListener("click", submit);
  $("upload").addEventListener("change", async () => {
    const file = $("upload").files[0];
    if (file) $("document").value = await file.text();
  });
  window.addEventListener("hashchange", route);
  showTokenState();
  route();
  setInterval(refresh, REFRESH_MS);
}

document.addEventListener("DOMContentLoaded", start);
