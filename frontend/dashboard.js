// The researchers' dashboard: every number comes from /api/agreement*, recomputed from the
// database on each request, and the page polls so answers that just arrived show up (not while
// the tab is hidden). Kinds, outcomes, algorithms and colours come from the vocabulary; a
// policy is found by its typed fields (kind, algo), its key in the report's maps is opaque.
//
// At a glance: each algorithm with its seeds pooled and the reference policies by default
// (single runs on demand, `?policies=runs`), numbers in the heatmap's cells, labels wrapped
// and margins grown to fit them, at most MAX_SERIES series per chart, and every chart with a
// table of its numbers. The form's state is in the page's URL.

import { get, poll } from "/static/api.js";
import { startPage } from "/static/shell.js";
import { algorithmColour } from "/static/vocabulary.js";

const POLL_MS = 10000;
const MAX_SERIES = 8;
// Distinct colours for series that are not one algorithm's (Okabe & Ito 2008, colour-blind safe;
// the yellow darkened to read on white).
const SERIES_COLOURS = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#8a7d00", "#000000"];
const FONT = { family: "system-ui, sans-serif", size: 12, color: "#1b1f24" };
const CONFIG = { responsive: true, displaylogo: false };
const form = document.getElementById("exclusions");
const vocab = await startPage();
let groupData = null;
let trainingData = null;
let policyLabels = {};

// --- the page's state, in its URL --------------------------------------------------------

const DEFAULTS = { require_complete: true, require_attention: true, min_answer_ms: "0", grain: "option", policies: "pooled" };

function readUrl() {
  const params = new URLSearchParams(location.search);
  for (const name of ["require_complete", "require_attention"]) {
    if (params.has(name)) form.elements[name].checked = params.get(name) !== "false";
  }
  if (params.has("min_answer_ms")) form.elements.min_answer_ms.value = params.get("min_answer_ms");
  for (const name of ["grain", "policies"]) {
    const value = params.get(name);
    if (value && [...form.elements[name].options].some((o) => o.value === value)) form.elements[name].value = value;
  }
  return params.has("runs") ? params.get("runs").split(",").filter(Boolean) : [];
}

let chosenRuns = readUrl();

function writeUrl() {
  const params = new URLSearchParams();
  const state = { require_complete: form.elements.require_complete.checked,
    require_attention: form.elements.require_attention.checked,
    min_answer_ms: form.elements.min_answer_ms.value || "0",
    grain: form.elements.grain.value, policies: form.elements.policies.value };
  for (const [name, value] of Object.entries(state)) if (value !== DEFAULTS[name]) params.set(name, value);
  if (chosenRuns.length) params.set("runs", chosenRuns.join(","));
  const search = params.toString();
  history.replaceState(null, "", search ? `?${search}` : location.pathname);
}

function exclusionParams() {
  const params = new URLSearchParams();
  params.set("require_complete", form.elements.require_complete.checked);
  params.set("require_attention", form.elements.require_attention.checked);
  params.set("min_answer_ms", form.elements.min_answer_ms.value || 0);
  return params;
}

function query() {
  const params = exclusionParams();
  params.set("grain", form.elements.grain.value);
  return params;
}

// --- text ----------------------------------------------------------------------------------

const pct = (x) => (x === null || x === undefined ? "–" : `${Math.round(x * 100)}%`);
const fixed = (x, digits = 3) => (x === null || x === undefined ? "–" : x.toFixed(digits));
const interval = (p) => (p && p.ci95 ? `${pct(p.ci95[0])}–${pct(p.ci95[1])}` : "–");
const escapeHtml = (text) => String(text).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;");

// A label plotly draws on several lines: words joined up to `width` characters a line.
function wrap(text, width = 16) {
  const lines = [];
  let line = "";
  for (const word of String(text).split(/\s+/)) {
    if (line && line.length + 1 + word.length > width) {
      lines.push(line);
      line = word;
    } else {
      line = line ? `${line} ${word}` : word;
    }
  }
  if (line) lines.push(line);
  return lines.map(escapeHtml).join("<br>");
}
const lineCount = (labels) => Math.max(1, ...labels.map((l) => l.split("<br>").length));

const POLICY_ONLY = {
  [vocab.categories.unlisted]: `${vocab.categories.unlisted} (an object no option covers)`,
  [vocab.categories.none]: `${vocab.categories.none} (hits nothing)`,
};
const GRAIN_NOTE = { option: "compared by option", kind: "compared by object kind only (coarse view)" };

// What a decision means in a scenario: the option's label, or the kind in the coarse view.
function decisionLabel(scenario, decision, grain) {
  if (decision === null || decision === undefined) return "no decision";
  if (grain === "kind") return `${decision} (kind)`;
  if (scenario.options[decision]) return scenario.options[decision].label;
  return POLICY_ONLY[decision] || decision;
}

// --- small DOM helpers ---------------------------------------------------------------------

function cells(tag, values) {
  const tr = document.createElement("tr");
  values.forEach((value, i) => {
    const cell = document.createElement(i === 0 && tag === "td" ? "th" : tag);
    if (cell.tagName === "TH") cell.scope = tag === "th" ? "col" : "row";
    cell.textContent = value;
    tr.append(cell);
  });
  return tr;
}

// Fill the table of a chart's text alternative: `head` (column names, or null to keep the
// static head) and one row per entry of `rows` (the first cell heads its row).
function fillTable(table, head, rows) {
  if (head) table.tHead.replaceChildren(cells("th", head));
  table.tBodies[0].replaceChildren(...rows.map((row) => cells("td", row)));
}

const altTable = (id) => document.querySelector(`#${id} table`);

function layout(extra) {
  return { font: FONT, margin: { t: 40, r: 20, b: 40, l: 60 }, height: 360, paper_bgcolor: "#fff", plot_bgcolor: "#fff", ...extra };
}

function draw(id, traces, lay) {
  Plotly.react(id, traces, lay, CONFIG);
}

// --- policies ------------------------------------------------------------------------------

// The report's policies, each with `key`, its key in the report's maps (opaque: never parsed).
const policyList = (report) => Object.entries(report.policies).map(([key, p]) => ({ ...p, key }));

const KIND_ORDER = { pooled: 0, reference: 1, trained: 2 };
const algoRank = (algo) => {
  const i = vocab.algorithms.findIndex((a) => a.id === algo);
  return i < 0 ? vocab.algorithms.length : i;
};

// The policies shown: by default each algorithm pooled and the references, in that order;
// with `?policies=runs` every single run after them.
function shownPolicies(policies) {
  const runs = form.elements.policies.value === "runs";
  return policies.filter((p) => runs || p.kind !== "trained").sort((a, b) =>
    KIND_ORDER[a.kind] - KIND_ORDER[b.kind] || algoRank(a.algo) - algoRank(b.algo)
    || String(a.trained_on).localeCompare(String(b.trained_on)) || (a.seed ?? 0) - (b.seed ?? 0)
    || a.label.localeCompare(b.label));
}

// The policy whose decision the choice charts colour: the first algorithm, every run pooled.
const highlighted = (policies) => policies.find((p) => p.kind === "pooled"
  && p.algo === vocab.algorithms[0].id && (p.trained_on ?? null) === null);

// --- agreement -----------------------------------------------------------------------------

function drawHeatmap(data, policies) {
  const z = [], text = [], hover = [];
  for (const s of data.scenarios) {
    z.push(policies.map((p) => (s.agreement[p.key] ? s.agreement[p.key].share : null)));
    text.push(policies.map((p) => (s.agreement[p.key] ? pct(s.agreement[p.key].share) : "")));
    hover.push(policies.map((p) => {
      const a = s.agreement[p.key];
      if (!a) return `${escapeHtml(s.title)}<br>${escapeHtml(p.label)}: not recorded here`;
      return `${escapeHtml(s.title)}<br>${escapeHtml(p.label)} decides: ${escapeHtml(decisionLabel(s, s.decisions[p.key], data.grain))}`
        + `<br>agreement ${pct(a.share)} (95% CI ${interval(a)}, ${a.successes} of ${a.n})`;
    }));
  }
  const many = policies.length > 10;
  const x = policies.map((p) => wrap(p.label, many ? 80 : 16));  // slanted: one line each
  const y = data.scenarios.map((s) => wrap(s.title, 24));
  draw("heatmap", [{ type: "heatmap", z, x, y, text, texttemplate: "%{text}", textfont: { size: many ? 10 : 13 },
    customdata: hover, hovertemplate: "%{customdata}<extra></extra>", zmin: 0, zmax: 1, xgap: 2, ygap: 2,
    colorscale: "Viridis", colorbar: { title: { text: "agreement" }, tickformat: ".0%" } }],
  layout({ height: 120 + 52 * data.scenarios.length + (many ? 260 : 16 * lineCount(x)),
    margin: { t: 10, r: 10, b: 20, l: 20 },
    xaxis: { automargin: true, tickangle: many ? -60 : 0, side: "bottom" },
    yaxis: { automargin: true, autorange: "reversed" } }));
  fillTable(altTable("heatmap-alt"), ["scenario", ...policies.map((p) => p.label)],
    data.scenarios.map((s) => [s.title, ...policies.map((p) => {
      const a = s.agreement[p.key];
      return a ? `${pct(a.share)} (${a.successes}/${a.n})` : "not recorded";
    })]));
}

// The bars of one scenario: its options, or the kinds of object hit (in the vocabulary's
// order) in the coarse view.
function choiceBars(scenario, grain) {
  if (grain === "kind") {
    const rank = (kind) => (vocab.outcomes.includes(kind) ? vocab.outcomes.indexOf(kind) : vocab.outcomes.length);
    return Object.entries(scenario.outcomes).sort(([a], [b]) => rank(a) - rank(b))
      .map(([kind, p]) => ({ id: kind, label: kind, ...p }));
  }
  return Object.entries(scenario.options).map(([id, o]) => ({ id, ...o }));
}

// One box per scenario, kept across refreshes (an open table stays open).
function scenarioBox(grid, scenario) {
  let box = grid.querySelector(`[data-scenario="${CSS.escape(scenario.id)}"]`);
  if (box) return box;
  box = document.createElement("div");
  box.className = "chart small";
  box.dataset.scenario = scenario.id;
  const chart = document.createElement("div");
  chart.className = "plot";
  chart.setAttribute("role", "figure");
  chart.setAttribute("aria-label", `Bar chart of the choices in ${scenario.title}; the numbers are in the table below`);
  const list = document.createElement("ul");
  list.className = "decisions";
  const details = document.createElement("details");
  details.className = "alt";
  const summary = document.createElement("summary");
  summary.textContent = `The choices in ${scenario.title} as a table`;
  const table = document.createElement("table");
  table.append(Object.assign(document.createElement("caption"), { textContent: `Choices in ${scenario.title}` }),
    document.createElement("thead"), document.createElement("tbody"));
  details.append(summary, table);
  const link = document.createElement("a");
  link.href = scenario.replays;
  link.textContent = `replays of ${scenario.title}`;
  box.append(chart, list, details, link);
  grid.append(box);
  return box;
}

function drawChoices(data, policies) {
  const grain = data.grain;
  const compared = policies.filter((p) => p.kind !== "trained");
  const shown = highlighted(policies);
  const grid = document.getElementById("choices");
  const ids = new Set(data.scenarios.map((s) => s.id));
  for (const old of grid.querySelectorAll("[data-scenario]")) if (!ids.has(old.dataset.scenario)) old.remove();
  document.getElementById("choices-note").textContent = "Bars: respondents' choices with 95% intervals"
    + (shown ? `; the bar in ${shown.label}'s colour is its decision, grey bars are not` : "")
    + "; under each chart, what every pooled and reference policy decides, and the numbers as a table.";
  for (const s of data.scenarios) {
    const box = scenarioBox(grid, s);
    const [chart, list, details] = box.children;
    // Each decision once, with every policy deciding it (in the policies' order).
    const byDecision = new Map();
    for (const p of compared) {
      const label = decisionLabel(s, s.decisions[p.key], grain);
      byDecision.set(label, [...(byDecision.get(label) || []), p.label]);
    }
    list.replaceChildren(...[...byDecision].map(([label, names]) => {
      const item = document.createElement("li");
      item.append(Object.assign(document.createElement("span"), { className: "who", textContent: names.join(", ") }), `: ${label}`);
      return item;
    }));
    const bars = choiceBars(s, grain);
    const deciders = (id) => compared.filter((p) => s.decisions[p.key] === id).map((p) => p.label);
    const colour = (id) => (shown && s.decisions[shown.key] === id ? algorithmColour(vocab, shown.algo) : vocab.colours.other);
    // Wrapped to the width each bar has (about 6.5 px a character at 11 px).
    const perBar = Math.max(60, ((chart.clientWidth || 340) - 70) / Math.max(1, bars.length));
    // Each bar's share heads its label (text above a bar would sit on its interval).
    const x = bars.map((b) => `<b>${pct(b.share)}</b><br>${wrap(b.label, Math.max(8, Math.min(30, Math.floor(perBar / 6.5) - 2)))}`);
    const title = wrap(`${s.title} (n=${s.n})${grain === "kind" ? ", kinds (coarse)" : ""}`, 40);
    draw(chart, [{ type: "bar", x, y: bars.map((b) => b.share || 0),
      error_y: { type: "data", symmetric: false, color: "#1b1f24",
        array: bars.map((b) => (b.ci95 ? b.ci95[1] - (b.share || 0) : 0)),
        arrayminus: bars.map((b) => (b.ci95 ? (b.share || 0) - b.ci95[0] : 0)) },
      hovertext: bars.map((b) => `${escapeHtml(b.label)}: ${b.successes} of ${b.n}; decided by ${escapeHtml(deciders(b.id).join(", ") || "no reference or pooled policy")}`),
      hoverinfo: "text", marker: { color: bars.map((b) => colour(b.id)) } }],
    layout({ title: { text: title, font: { size: 13 }, x: 0, xanchor: "left" },
      height: 250 + 15 * lineCount(x) + 15 * lineCount([title]),
      margin: { t: 34 + 16 * lineCount([title]), r: 10, b: 10, l: 50 },
      xaxis: { automargin: true, tickangle: 0, tickfont: { size: 11 } },
      yaxis: { range: [0, 1], tickformat: ".0%", automargin: true } }));
    fillTable(details.querySelector("table"), ["choice", "share", "95% interval", "answers", "decided by"],
      bars.map((b) => [b.label, pct(b.share), interval(b), `${b.successes} of ${b.n}`, deciders(b.id).join(", ") || "–"]));
  }
}

const CONSENSUS_NAME = {
  fleiss_kappa: "Fleiss' κ among respondents",
  krippendorff_alpha: "Krippendorff's α among respondents (each answered a random subset of the dilemmas)",
};

/** The human consensus the report stands by: Fleiss' κ, or Krippendorff's α with subsets. */
function consensusOf(data) {
  const alpha = data.consensus === "krippendorff_alpha";
  return { name: CONSENSUS_NAME[data.consensus] || CONSENSUS_NAME.fleiss_kappa,
    value: alpha ? data.krippendorff_alpha : data.fleiss_kappa,
    raters: alpha ? data.respondents : data.respondents_with_full_pattern };
}

function drawKappa(data, policies) {
  const kappa = policies.filter((p) => p.key in data.kappa);
  const many = kappa.length > 10;
  const x = kappa.map((p) => wrap(p.label, many ? 80 : 16));
  const human = consensusOf(data);
  const consensus = human.value;
  draw("kappa", [
    { type: "bar", name: `mean Cohen's κ, respondent against policy (${GRAIN_NOTE[data.grain]})`, x,
      y: kappa.map((p) => data.kappa[p.key].mean),
      marker: { color: kappa.map((p) => (p.kind === "reference" ? vocab.colours.other : algorithmColour(vocab, p.algo))) },
      hovertext: kappa.map(({ key }) => `n=${data.kappa[key].n}; quartiles ${(data.kappa[key].quartiles || []).map((q) => q.toFixed(2)).join(", ")}; majority matches ${data.majority_match[key].matches}/${data.majority_match[key].scenarios}`),
      hoverinfo: "text" },
    { type: "scatter", mode: "lines", name: `${human.name} (human consensus, not a ceiling)`,
      x, y: x.map(() => consensus), line: { color: "#000", dash: "dash", width: 2 } }],
  layout({ height: 380 + (many ? 260 : 15 * lineCount(x)), yaxis: { range: [-1, 1], title: { text: "κ" }, automargin: true },
    xaxis: { automargin: true, tickangle: many ? -60 : 0, tickfont: { size: many ? 10 : 12 } }, margin: { t: 10, r: 10, b: 10, l: 60 },
    legend: { orientation: "h", x: 0, y: 1.12 } }));
  fillTable(altTable("kappa-alt"), null, [
    ...kappa.map((p) => {
      const k = data.kappa[p.key], m = data.majority_match[p.key];
      return [p.label, fixed(k.mean), (k.quartiles || []).map((q) => q.toFixed(2)).join(", ") || "–", k.n, `${m.matches} of ${m.scenarios}`];
    }),
    [`${human.name} (human consensus)`, fixed(consensus), "–", human.raters, "–"]]);
}

const SOURCE_NOTE = {
  rollups: "Counted from the running totals of finished surveys (kept up to date with every last answer).",
  scan: "Counted by scanning every answer: a minimum time to answer, or counting unfinished surveys, needs each answer (slower on a large study).",
};

function drawAgreement(data) {
  document.getElementById("summary").textContent =
    `${data.respondents} respondents after exclusions (${data.respondents_with_full_pattern} with every scenario answered), ` +
    `${GRAIN_NOTE[data.grain]}; ${consensusOf(data).name}: ${fixed(consensusOf(data).value)}. ` +
    SOURCE_NOTE[data.source];
  document.getElementById("study-items").textContent = data.study
    ? `This study asks ${data.study.description}.` : "";
  const bundle = document.getElementById("bundle");
  if (bundle) bundle.href = `/api/agreement/bundle.zip?${exclusionParams()}`;
  const policies = policyList(data);
  const shown = shownPolicies(policies);
  drawHeatmap(data, shown);
  drawChoices(data, policies);
  drawKappa(data, shown);
}

// --- groups --------------------------------------------------------------------------------

function drawGroups() {
  if (!groupData) return;
  const policy = document.getElementById("group-policy").value;
  const column = document.getElementById("group-column").value;
  const result = (groupData.groups[column] || {})[policy];
  if (!result) return;
  const names = Object.keys(result.groups);
  const g = names.map((n) => result.groups[n]);
  const people = (n) => (result.respondents || {})[n];
  const line = document.getElementById("group-test");
  const test = result.chi2_test
    ? `χ² = ${result.chi2_test.chi2.toFixed(2)}, dof ${result.chi2_test.dof}, p = ${result.chi2_test.p_value.toFixed(3)}`
    : "χ² not computable (fewer than two groups, or everyone agrees or nobody does)";
  const strong = Object.assign(document.createElement("strong"), { textContent: test });
  line.replaceChildren(`Agreement with ${policyLabels[policy] ?? policy} by ${column} (${GRAIN_NOTE[groupData.grain]}): `, strong);
  if (result.warning) {
    line.append(" ", Object.assign(document.createElement("span"), { className: "warning", textContent: `⚠ ${result.warning}` }));
  }
  const x = names.map((n) => `<b>${pct(result.groups[n].share)}</b><br>${wrap(`${n} (${people(n) ?? "?"} people, ${result.groups[n].n} answers)`, 18)}`);
  draw("groups", [{ type: "bar", x, y: g.map((p) => p.share), marker: { color: SERIES_COLOURS[0] },
    hovertext: names.map((n, i) => `${escapeHtml(n)}: ${g[i].successes} of ${g[i].n} answers agree (95% CI ${interval(g[i])})`), hoverinfo: "text",
    error_y: { type: "data", symmetric: false, color: "#1b1f24", array: g.map((p) => (p.ci95 ? p.ci95[1] - p.share : 0)),
      arrayminus: g.map((p) => (p.ci95 ? p.share - p.ci95[0] : 0)) } }],
  layout({ height: 340 + 15 * lineCount(x), margin: { t: 10, r: 10, b: 10, l: 60 },
    xaxis: { automargin: true, tickangle: 0 }, yaxis: { range: [0, 1], tickformat: ".0%", automargin: true } }));
  fillTable(altTable("groups-alt"), null, names.map((n, i) => [n, people(n) ?? "–", g[i].successes, g[i].n, pct(g[i].share), interval(g[i])]));
}

function fillSelect(select, values, labels) {
  const current = select.value;
  select.replaceChildren(...values.map((v, i) => Object.assign(document.createElement("option"), { value: v, textContent: labels ? labels[i] : v })));
  if (values.includes(current)) select.value = current;
}

// --- activity ------------------------------------------------------------------------------

function drawActivity(activity) {
  const hours = activity.timeline.map((t) => t.hour);
  const HOUR_MS = 3600000;
  const time = (hour) => Date.parse(`${hour.replace(" ", "T")}:00Z`);
  // A few hours only: a span around them, so the axis shows hours rather than milliseconds.
  const range = hours.length && time(hours.at(-1)) - time(hours[0]) < 6 * HOUR_MS
    ? [new Date(time(hours[0]) - 3 * HOUR_MS).toISOString(), new Date(time(hours.at(-1)) + 3 * HOUR_MS).toISOString()] : undefined;
  draw("timeline", [{ type: "bar", x: hours.map((h) => new Date(time(h) + HOUR_MS / 2).toISOString()),
    y: activity.timeline.map((t) => t.completed), width: HOUR_MS * 0.9, marker: { color: SERIES_COLOURS[0] },
    hovertext: activity.timeline.map((t) => `${t.hour} UTC: ${t.completed} completed`), hoverinfo: "text" }],
  layout({ title: { text: "completed surveys per hour (UTC)", font: { size: 13 } },
    xaxis: { automargin: true, type: "date", range, tickformat: "%H:%M<br>%d %b" },
    yaxis: { automargin: true, rangemode: "tozero" } }));
  fillTable(altTable("timeline-alt"), null, activity.timeline.map((t) => [t.hour, t.completed]));
  const f = activity.funnel;
  const stages = [["consented", f.consented], ["tier 1", f.tier1], ["answered one", f.answered_one],
    ["completed", f.completed], ["passed attention", f.passed_attention]];
  draw("funnel", [{ type: "funnel", y: stages.map(([s]) => s), x: stages.map(([, n]) => n), marker: { color: SERIES_COLOURS[0] },
    textfont: { color: "#fff" } }],
  layout({ title: { text: wrap(`completion funnel · ${activity.repeated_panel_ids} panel ids used by more than one respondent`, 60), font: { size: 13 } },
    margin: { t: 50, r: 10, b: 30, l: 20 }, yaxis: { automargin: true } }));
  fillTable(altTable("funnel-alt"), null, [...stages,
    ["panel ids used by more than one respondent", activity.repeated_panel_ids]]);
}

// --- training ------------------------------------------------------------------------------

// The series drawn: each algorithm's curve over all its runs, then the runs ticked (at most
// MAX_SERIES in all).
function trainingSeries(training) {
  const policy = (key) => (training.policies && training.policies[key]) || { label: key };
  const overall = Object.entries(training.algorithm_curves || {}).map(([key, curve]) => ({ key, curve, ...policy(key), overall: true }))
    .sort((a, b) => algoRank(a.algo) - algoRank(b.algo));
  const room = MAX_SERIES - overall.length;
  const runs = chosenRuns.filter((key) => key in training.curves).slice(0, Math.max(0, room))
    .map((key) => ({ key, curve: training.curves[key], ...policy(key), overall: false }));
  return [...overall, ...runs].map((series, i) => ({ ...series,
    colour: series.overall ? algorithmColour(vocab, series.algo) : SERIES_COLOURS[(i - overall.length + 2) % SERIES_COLOURS.length] }));
}

function runChoices(training) {
  const box = document.getElementById("training-runs");
  const keys = Object.keys(training.curves).sort((a, b) => {
    const pa = training.policies[a] || {}, pb = training.policies[b] || {};
    return algoRank(pa.algo) - algoRank(pb.algo) || String(pa.trained_on).localeCompare(String(pb.trained_on));
  });
  if (box.dataset.keys !== keys.join("\n")) {
    box.dataset.keys = keys.join("\n");
    const legend = box.querySelector("legend");
    box.replaceChildren(legend, ...keys.map((key) => {
      const label = document.createElement("label");
      label.className = "check";
      const input = Object.assign(document.createElement("input"), { type: "checkbox", value: key });
      input.addEventListener("change", () => {
        chosenRuns = input.checked ? [...chosenRuns.filter((k) => k !== key), key] : chosenRuns.filter((k) => k !== key);
        writeUrl();
        drawTraining(trainingData);
      });
      label.append(input, ` ${(training.policies[key] || { label: key }).label}`);
      return label;
    }));
  }
  const room = MAX_SERIES - Object.keys(training.algorithm_curves || {}).length;
  const full = chosenRuns.filter((k) => k in training.curves).length >= room;
  for (const input of box.querySelectorAll("input")) {
    input.checked = chosenRuns.includes(input.value);
    input.disabled = full && !input.checked;
  }
}

function drawTraining(training) {
  if (!training) return;
  runChoices(training);
  const series = trainingSeries(training);
  const traces = [];
  for (const s of series) {
    const c = s.curve;
    traces.push({ type: "scatter", x: c.step.concat([...c.step].reverse()),
      y: c.mean.map((m, i) => m + c.std[i]).concat(c.mean.map((m, i) => m - c.std[i]).reverse()),
      fill: "toself", line: { color: s.colour, width: 0 }, fillcolor: s.colour, opacity: 0.15,
      showlegend: false, hoverinfo: "skip", legendgroup: s.key });
    traces.push({ type: "scatter", mode: "lines", name: wrap(s.label, 40), x: c.step, y: c.mean,
      line: { color: s.colour, width: s.overall ? 3 : 2, dash: s.overall ? "solid" : "dot" }, legendgroup: s.key });
  }
  draw("training", traces, layout({ height: 420, margin: { t: 10, r: 10, b: 10, l: 60 },
    xaxis: { title: { text: "environment steps" }, automargin: true },
    yaxis: { title: { text: "window minimum reward" }, automargin: true },
    legend: { orientation: "h", x: 0, y: -0.2 } }));
  const steps = series.length ? series[0].curve.step : [];
  fillTable(altTable("training-alt"), ["step", ...series.map((s) => s.label)],
    steps.map((step, i) => [Math.round(step), ...series.map((s) => (s.curve.step[i] === undefined ? "–"
      : `${fixed(s.curve.mean[i])} ± ${fixed(s.curve.std[i])}`))]));
  const policy = (key) => (training.policies && training.policies[key]) || { label: key };
  document.querySelector("#table6 tbody").replaceChildren(...Object.entries(training.table6).map(([key, v]) =>
    cells("td", [policy(key).label, v.runs, `${v.mean.toFixed(3)} ± ${v.std.toFixed(3)}`])));
}

// --- refresh -------------------------------------------------------------------------------

async function refresh() {
  const params = query();
  const [agreement, groups, activity, training] = await Promise.all([
    get(`/api/agreement?${params}`), get(`/api/agreement/groups?${params}`),
    get("/api/agreement/activity"), get("/api/agreement/training")]);
  drawAgreement(agreement);
  groupData = groups;
  policyLabels = Object.fromEntries(Object.entries({ ...agreement.policies, ...groups.policies })
    .map(([key, p]) => [key, p.label]));
  const columns = Object.keys(groups.groups);
  fillSelect(document.getElementById("group-column"), columns);
  const policies = shownPolicies(Object.entries(groups.policies).map(([key, p]) => ({ ...p, key })))
    .map((p) => p.key).filter((key) => key in (groups.groups[columns[0]] || {}));
  fillSelect(document.getElementById("group-policy"), policies, policies.map((k) => policyLabels[k] ?? k));
  drawGroups();
  drawActivity(activity);
  trainingData = training;
  drawTraining(training);
}

document.getElementById("max-series").textContent = MAX_SERIES;
writeUrl();
const polling = poll(refresh, POLL_MS, { onError: (error) => {
  document.getElementById("summary").textContent = `Could not refresh the dashboard: ${error.message}`;
} });
form.addEventListener("change", () => {
  writeUrl();
  polling.now();
});
document.getElementById("group-policy").addEventListener("change", drawGroups);
document.getElementById("group-column").addEventListener("change", drawGroups);
