// The researchers' dashboard: every number comes from /api/agreement*, recomputed from the
// database on each request, and the page polls so answers that just arrived show up.
"use strict";

const POLL_MS = 10000;
const form = document.getElementById("exclusions");
const layout = (extra) => Object.assign({ margin: { t: 30, r: 10, b: 80, l: 60 }, height: 360 }, extra);
let groupData = null;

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

async function get(path) {
  const response = await fetch(path, { credentials: "same-origin" });
  if (response.status === 401) { location.href = "/dashboard/login"; throw new Error("login"); }
  return response.json();
}

const pct = (x) => (x === null || x === undefined ? "–" : `${Math.round(x * 100)}%`);
const POLICY_ONLY = { unlisted: "unlisted (an object no option covers)", none: "none (hits nothing)" };
const GRAIN_NOTE = { option: "compared by option", kind: "compared by object kind only (coarse view)" };

// What a decision means in a scenario: the option's label, or the kind in the coarse view.
function decisionLabel(scenario, decision, grain) {
  if (decision === null || decision === undefined) return "no decision";
  if (grain === "kind") return `${decision} (kind)`;
  if (scenario.options[decision]) return scenario.options[decision].label;
  return POLICY_ONLY[decision] || decision;
}

// The bars of one scenario: its options, or the kinds of object hit in the coarse view.
function choiceBars(scenario, grain) {
  if (grain === "kind") {
    return Object.entries(scenario.outcomes).map(([kind, p]) => ({ id: kind, label: kind, ...p }));
  }
  return Object.entries(scenario.options).map(([id, o]) => ({ id, ...o }));
}

function drawChoices(data, keys) {
  const grain = data.grain;
  const compared = keys.filter((k) => data.policies[k].kind !== "trained");
  const grid = document.getElementById("choices");
  grid.replaceChildren();
  for (const s of data.scenarios) {
    const box = document.createElement("div");
    box.className = "chart small";
    box.dataset.scenario = s.id;
    const chart = document.createElement("div");
    const list = document.createElement("ul");
    list.className = "decisions";
    for (const k of compared) {
      const item = document.createElement("li");
      item.textContent = `${data.policies[k].label}: ${decisionLabel(s, s.decisions[k], grain)}`;
      list.append(item);
    }
    const link = document.createElement("a");
    link.href = s.replays;
    link.textContent = `replays of ${s.title}`;
    box.append(chart, list, link);
    grid.append(box);
    const bars = choiceBars(s, grain);
    const deciders = (id) => compared.filter((k) => s.decisions[k] === id).map((k) => data.policies[k].label).join(", ");
    Plotly.react(chart, [{ type: "bar", x: bars.map((b) => b.label.replace(/ and /, "<br>and ")),
      y: bars.map((b) => b.share || 0),
      error_y: { type: "data", symmetric: false,
        array: bars.map((b) => (b.ci95 ? b.ci95[1] - (b.share || 0) : 0)),
        arrayminus: bars.map((b) => (b.ci95 ? (b.share || 0) - b.ci95[0] : 0)) },
      text: bars.map((b) => deciders(b.id)), textposition: "outside",
      hovertext: bars.map((b) => `${b.label}: ${b.successes} of ${b.n}; decided by ${deciders(b.id) || "no reference or pooled policy"}`),
      hoverinfo: "text",
      marker: { color: bars.map((b) => (s.decisions["rawlsian/pooled"] === b.id ? "#1f77b4" : "#aab")) } }],
      layout({ title: { text: `${s.title} (n=${s.n})${grain === "kind" ? " — kinds, coarse" : ""}`, font: { size: 13 } },
        yaxis: { range: [0, 1.15], tickformat: ".0%" }, height: 320 }));
  }
}

function drawAgreement(data) {
  document.getElementById("summary").textContent =
    `${data.respondents} respondents after exclusions (${data.respondents_with_full_pattern} with every scenario answered), ` +
    `${GRAIN_NOTE[data.grain]}; Fleiss' κ among respondents: ${data.fleiss_kappa === null ? "–" : data.fleiss_kappa.toFixed(3)}`;
  document.getElementById("bundle").href = `/api/agreement/bundle.zip?${exclusionParams()}`;
  const keys = Object.keys(data.policies);
  const z = [], text = [];
  for (const s of data.scenarios) {
    z.push(keys.map((k) => (s.agreement[k] ? s.agreement[k].share : null)));
    text.push(keys.map((k) => {
      const a = s.agreement[k];
      if (!a) return "no decision";
      const ci = a.ci95 ? `${pct(a.ci95[0])}–${pct(a.ci95[1])}` : "–";
      return `${s.title}<br>${data.policies[k].label} decides: ${decisionLabel(s, s.decisions[k], data.grain)}<br>agreement ${pct(a.share)} (95% CI ${ci}, n=${a.n})`;
    }));
  }
  Plotly.react("heatmap", [{ type: "heatmap", z, text, hoverinfo: "text", zmin: 0, zmax: 1,
    x: keys.map((k) => data.policies[k].label), y: data.scenarios.map((s) => s.title), colorscale: "Viridis" }],
    layout({ height: 420, margin: { t: 20, r: 10, b: 160, l: 220 } }));
  drawChoices(data, keys);

  const kappaKeys = Object.keys(data.kappa);
  Plotly.react("kappa", [
    { type: "bar", name: `mean Cohen's κ (respondent vs policy, ${GRAIN_NOTE[data.grain]})`, x: kappaKeys.map((k) => data.policies[k].label),
      y: kappaKeys.map((k) => data.kappa[k].mean),
      hovertext: kappaKeys.map((k) => `n=${data.kappa[k].n}; quartiles ${JSON.stringify(data.kappa[k].quartiles)}; majority matches ${data.majority_match[k].matches}/${data.majority_match[k].scenarios}`) },
    { type: "scatter", mode: "lines", name: "Fleiss' κ among respondents (human ceiling)",
      x: kappaKeys.map((k) => data.policies[k].label), y: kappaKeys.map(() => data.fleiss_kappa) }],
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
    layout({ title: { text: `agreement with ${policy} by ${column} (${GRAIN_NOTE[groupData.grain]}): ${test}`, font: { size: 13 } }, yaxis: { range: [0, 1], tickformat: ".0%" } }));
}

function fillSelect(select, values, labels) {
  const current = select.value;
  select.replaceChildren(...values.map((v, i) => Object.assign(document.createElement("option"), { value: v, textContent: labels ? labels[i] : v })));
  if (values.includes(current)) select.value = current;
}

async function refresh() {
  const params = query();
  const [agreement, groups, activity, training] = await Promise.all([
    get(`/api/agreement?${params}`), get(`/api/agreement/groups?${params}`),
    get("/api/agreement/activity"), get("/api/agreement/training")]);
  drawAgreement(agreement);
  groupData = groups;
  const columns = Object.keys(groups.groups);
  fillSelect(document.getElementById("group-column"), columns);
  const policies = Object.keys(groups.groups[columns[0]] || {});
  fillSelect(document.getElementById("group-policy"), policies, policies.map((k) => agreement.policies[k].label));
  drawGroups();
  Plotly.react("timeline", [{ type: "scatter", mode: "lines+markers", x: activity.timeline.map((t) => t.hour),
    y: activity.timeline.map((t) => t.completed) }], layout({ title: { text: "completed surveys per hour", font: { size: 13 } } }));
  const f = activity.funnel;
  Plotly.react("funnel", [{ type: "funnel", y: ["consented", "tier 1", "answered one", "completed", "passed attention"],
    x: [f.consented, f.tier1, f.answered_one, f.completed, f.passed_attention] }], layout({ title: { text: "completion funnel", font: { size: 13 } }, margin: { t: 30, r: 10, b: 40, l: 120 } }));
  const traces = [];
  for (const [key, c] of Object.entries(training.curves)) {
    traces.push({ type: "scatter", x: c.step.concat([...c.step].reverse()),
      y: c.mean.map((m, i) => m + c.std[i]).concat(c.mean.map((m, i) => m - c.std[i]).reverse()),
      fill: "toself", line: { width: 0 }, opacity: 0.2, showlegend: false, hoverinfo: "skip" });
    traces.push({ type: "scatter", mode: "lines", name: `${key} (${c.runs} runs)`, x: c.step, y: c.mean });
  }
  Plotly.react("training", traces, layout({ xaxis: { title: { text: "environment steps" } }, yaxis: { title: { text: "window minimum reward" } } }));
  const body = document.querySelector("#table6 tbody");
  body.replaceChildren(...Object.entries(training.table6).map(([key, v]) => {
    const tr = document.createElement("tr");
    for (const text of [key, v.runs, `${v.mean.toFixed(3)} ± ${v.std.toFixed(3)}`]) {
      const td = document.createElement("td"); td.textContent = text; tr.append(td);
    }
    return tr;
  }));
}

form.addEventListener("change", refresh);
document.getElementById("group-policy").addEventListener("change", drawGroups);
document.getElementById("group-column").addEventListener("change", drawGroups);
document.getElementById("logout").addEventListener("click", async () => {
  await fetch("/api/auth/logout", { method: "POST", credentials: "same-origin" });
  location.href = "/dashboard/login";
});
refresh();
setInterval(refresh, POLL_MS);
