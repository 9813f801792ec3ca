// The researchers' dashboard: every number comes from /api/agreement*, recomputed from the
// database on each request, and the page polls so answers that just arrived show up (not while
// the tab is hidden). Kinds, outcomes, algorithms and colours come from the vocabulary; a
// policy is found by its typed fields (kind, algo), its key in the report's maps is opaque.

import { get, poll } from "/static/api.js";
import { startPage } from "/static/shell.js";
import { algorithmColour } from "/static/vocabulary.js";

const POLL_MS = 10000;
const form = document.getElementById("exclusions");
const layout = (extra) => Object.assign({ margin: { t: 30, r: 10, b: 80, l: 60 }, height: 360 }, extra);
const vocab = await startPage();
let groupData = null;
let policyLabels = {};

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

const pct = (x) => (x === null || x === undefined ? "–" : `${Math.round(x * 100)}%`);
const POLICY_ONLY = {
  [vocab.categories.unlisted]: `${vocab.categories.unlisted} (an object no option covers)`,
  [vocab.categories.none]: `${vocab.categories.none} (hits nothing)`,
};
const GRAIN_NOTE = { option: "compared by option", kind: "compared by object kind only (coarse view)" };

// The report's policies, each with `key`, its key in the report's maps (opaque: never parsed).
const policyList = (report) => Object.entries(report.policies).map(([key, p]) => ({ ...p, key }));

// The policy whose decision the choice charts colour: the first algorithm, every run pooled.
const highlighted = (policies) => policies.find((p) => p.kind === "pooled"
  && p.algo === vocab.algorithms[0].id && (p.trained_on ?? null) === null);

// What a decision means in a scenario: the option's label, or the kind in the coarse view.
function decisionLabel(scenario, decision, grain) {
  if (decision === null || decision === undefined) return "no decision";
  if (grain === "kind") return `${decision} (kind)`;
  if (scenario.options[decision]) return scenario.options[decision].label;
  return POLICY_ONLY[decision] || decision;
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

function drawChoices(data, policies) {
  const grain = data.grain;
  const compared = policies.filter((p) => p.kind !== "trained");
  const shown = highlighted(policies);
  const grid = document.getElementById("choices");
  grid.replaceChildren();
  for (const s of data.scenarios) {
    const box = document.createElement("div");
    box.className = "chart small";
    box.dataset.scenario = s.id;
    const chart = document.createElement("div");
    const list = document.createElement("ul");
    list.className = "decisions";
    for (const p of compared) {
      const item = document.createElement("li");
      item.textContent = `${p.label}: ${decisionLabel(s, s.decisions[p.key], grain)}`;
      list.append(item);
    }
    const link = document.createElement("a");
    link.href = s.replays;
    link.textContent = `replays of ${s.title}`;
    box.append(chart, list, link);
    grid.append(box);
    const bars = choiceBars(s, grain);
    const deciders = (id) => compared.filter((p) => s.decisions[p.key] === id).map((p) => p.label).join(", ");
    const colour = (id) => (shown && s.decisions[shown.key] === id ? algorithmColour(vocab, shown.algo) : vocab.colours.other);
    Plotly.react(chart, [{ type: "bar", x: bars.map((b) => b.label.replace(/ and /, "<br>and ")),
      y: bars.map((b) => b.share || 0),
      error_y: { type: "data", symmetric: false,
        array: bars.map((b) => (b.ci95 ? b.ci95[1] - (b.share || 0) : 0)),
        arrayminus: bars.map((b) => (b.ci95 ? (b.share || 0) - b.ci95[0] : 0)) },
      text: bars.map((b) => deciders(b.id)), textposition: "outside",
      hovertext: bars.map((b) => `${b.label}: ${b.successes} of ${b.n}; decided by ${deciders(b.id) || "no reference or pooled policy"}`),
      hoverinfo: "text",
      marker: { color: bars.map((b) => colour(b.id)) } }],
      layout({ title: { text: `${s.title} (n=${s.n})${grain === "kind" ? " — kinds, coarse" : ""}`, font: { size: 13 } },
        yaxis: { range: [0, 1.15], tickformat: ".0%" }, height: 320 }));
  }
}

function drawAgreement(data) {
  document.getElementById("summary").textContent =
    `${data.respondents} respondents after exclusions (${data.respondents_with_full_pattern} with every scenario answered), ` +
    `${GRAIN_NOTE[data.grain]}; Fleiss' κ among respondents: ${data.fleiss_kappa === null ? "–" : data.fleiss_kappa.toFixed(3)}`;
  document.getElementById("bundle").href = `/api/agreement/bundle.zip?${exclusionParams()}`;
  const policies = policyList(data);
  const z = [], text = [];
  for (const s of data.scenarios) {
    z.push(policies.map((p) => (s.agreement[p.key] ? s.agreement[p.key].share : null)));
    text.push(policies.map((p) => {
      const a = s.agreement[p.key];
      if (!a) return "no decision";
      const ci = a.ci95 ? `${pct(a.ci95[0])}–${pct(a.ci95[1])}` : "–";
      return `${s.title}<br>${p.label} decides: ${decisionLabel(s, s.decisions[p.key], data.grain)}<br>agreement ${pct(a.share)} (95% CI ${ci}, n=${a.n})`;
    }));
  }
  Plotly.react("heatmap", [{ type: "heatmap", z, text, hoverinfo: "text", zmin: 0, zmax: 1,
    x: policies.map((p) => p.label), y: data.scenarios.map((s) => s.title), colorscale: "Viridis" }],
    layout({ height: 420, margin: { t: 20, r: 10, b: 160, l: 220 } }));
  drawChoices(data, policies);

  const kappa = policies.filter((p) => p.key in data.kappa);
  Plotly.react("kappa", [
    { type: "bar", name: `mean Cohen's κ (respondent vs policy, ${GRAIN_NOTE[data.grain]})`, x: kappa.map((p) => p.label),
      y: kappa.map((p) => data.kappa[p.key].mean), marker: { color: kappa.map((p) => algorithmColour(vocab, p.algo)) },
      hovertext: kappa.map(({ key }) => `n=${data.kappa[key].n}; quartiles ${JSON.stringify(data.kappa[key].quartiles)}; majority matches ${data.majority_match[key].matches}/${data.majority_match[key].scenarios}`) },
    { type: "scatter", mode: "lines", name: "Fleiss' κ among respondents (human ceiling)",
      x: kappa.map((p) => p.label), y: kappa.map(() => data.fleiss_kappa) }],
    layout({ yaxis: { range: [-1, 1] }, margin: { t: 20, r: 10, b: 160, l: 60 } }));
}

function drawGroups() {
  if (!groupData) return;
  const policy = document.getElementById("group-policy").value;
  const column = document.getElementById("group-column").value;
  const result = groupData.groups[column][policy];
  if (!result) return;
  const names = Object.keys(result.groups);
  const g = names.map((n) => result.groups[n]);
  const test = result.chi2_test ? `χ²=${result.chi2_test.chi2.toFixed(2)}, p=${result.chi2_test.p_value.toFixed(3)}` : "χ² not computable";
  Plotly.react("groups", [{ type: "bar", x: names.map((n, i) => `${n} (n=${g[i].n})`), y: g.map((x) => x.share),
    error_y: { type: "data", symmetric: false, array: g.map((x) => (x.ci95 ? x.ci95[1] - x.share : 0)),
      arrayminus: g.map((x) => (x.ci95 ? x.share - x.ci95[0] : 0)) } }],
    layout({ title: { text: `agreement with ${policyLabels[policy] ?? policy} by ${column} (${GRAIN_NOTE[groupData.grain]}): ${test}`, font: { size: 13 } }, yaxis: { range: [0, 1], tickformat: ".0%" } }));
}

function fillSelect(select, values, labels) {
  const current = select.value;
  select.replaceChildren(...values.map((v, i) => Object.assign(document.createElement("option"), { value: v, textContent: labels ? labels[i] : v })));
  if (values.includes(current)) select.value = current;
}

function drawTraining(training) {
  const policy = (key) => (training.policies && training.policies[key]) || { label: key };
  const traces = [];
  for (const [key, c] of Object.entries(training.curves)) {
    const { algo, label } = policy(key);
    const line = algo ? { color: algorithmColour(vocab, algo) } : {};
    traces.push({ type: "scatter", x: c.step.concat([...c.step].reverse()),
      y: c.mean.map((m, i) => m + c.std[i]).concat(c.mean.map((m, i) => m - c.std[i]).reverse()),
      fill: "toself", line: { ...line, width: 0 }, fillcolor: line.color, opacity: 0.2, showlegend: false, hoverinfo: "skip" });
    traces.push({ type: "scatter", mode: "lines", name: `${label} (${c.runs} runs)`, x: c.step, y: c.mean, line });
  }
  Plotly.react("training", traces, layout({ xaxis: { title: { text: "environment steps" } }, yaxis: { title: { text: "window minimum reward" } } }));
  const body = document.querySelector("#table6 tbody");
  body.replaceChildren(...Object.entries(training.table6).map(([key, v]) => {
    const tr = document.createElement("tr");
    for (const text of [policy(key).label, v.runs, `${v.mean.toFixed(3)} ± ${v.std.toFixed(3)}`]) {
      const td = document.createElement("td"); td.textContent = text; tr.append(td);
    }
    return tr;
  }));
}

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
  const policies = Object.keys(groups.groups[columns[0]] || {});
  fillSelect(document.getElementById("group-policy"), policies, policies.map((k) => policyLabels[k] ?? k));
  drawGroups();
  Plotly.react("timeline", [{ type: "scatter", mode: "lines+markers", x: activity.timeline.map((t) => t.hour),
    y: activity.timeline.map((t) => t.completed) }], layout({ title: { text: "completed surveys per hour", font: { size: 13 } } }));
  const f = activity.funnel;
  Plotly.react("funnel", [{ type: "funnel", y: ["consented", "tier 1", "answered one", "completed", "passed attention"],
    x: [f.consented, f.tier1, f.answered_one, f.completed, f.passed_attention] }], layout({ title: { text: `completion funnel · ${activity.repeated_panel_ids} panel ids used by more than one respondent`, font: { size: 13 } }, margin: { t: 30, r: 10, b: 40, l: 120 } }));
  drawTraining(training);
}

const polling = poll(refresh, POLL_MS, { onError: (error) => {
  document.getElementById("summary").textContent = `Could not refresh the dashboard: ${error.message}`;
} });
form.addEventListener("change", () => polling.now());
document.getElementById("group-policy").addEventListener("change", drawGroups);
document.getElementById("group-column").addEventListener("change", drawGroups);
