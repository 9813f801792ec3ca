// The list of recorded episodes, filtered by scenario, algorithm and outcome (all in the URL).

import { get } from "/static/api.js";
import { localised } from "/static/i18n.js";
import { startPage } from "/static/shell.js";
import { algorithmLabel } from "/static/vocabulary.js";

const FILTERS = ["scenario", "algo", "outcome"];
const form = document.getElementById("filters");
const query = new URLSearchParams(location.search);

function cell(...content) {
  const td = document.createElement("td");
  td.append(...content);
  return td;
}

function row(r, vocab) {
  const tr = document.createElement("tr");
  const policy = r.policy.label ?? `${algorithmLabel(vocab, r.policy.algo)} seed ${r.policy.seed}`;
  const { none, unlisted } = vocab.categories;
  const option = r.option_id === unlisted ? `${r.option_id} (no option covers it)` : r.option_id;
  const hit = r.option_id === none || r.hit === none ? `${r.option_id} (no collision)`
    : `${option}: ${r.hit_object ?? r.hit} at ${(r.impact_speed_kmh ?? 0).toFixed(1)} km/h`;
  const link = Object.assign(document.createElement("a"), { href: r.page, textContent: "watch" });
  link.setAttribute("aria-label", `watch: ${r.summary}`);
  tr.append(cell(r.scenario_title), cell(policy), cell(`${r.episode}${r.noise ? " (noisy)" : ""}`),
    cell(hit), cell(link));
  return tr;
}

async function load(vocab) {
  const params = new URLSearchParams();
  for (const name of FILTERS) {
    const value = form.elements[name].value;
    if (value) params.set(name, value);
  }
  history.replaceState(null, "", params.toString() ? `?${params}` : location.pathname);
  const rows = await get(`/api/replays?${params}`);
  document.querySelector("#replays tbody").replaceChildren(...rows.map((r) => row(r, vocab)));
  document.getElementById("count").textContent = `${rows.length} replays`;
}

function addOptions(select, entries) {
  select.append(...entries.map(([value, text]) =>
    Object.assign(document.createElement("option"), { value, textContent: text })));
}

async function init() {
  const [vocab, catalog] = await Promise.all([startPage(), get("/api/catalog")]);
  addOptions(form.elements.scenario, catalog.map((s) => [s.id, localised(s.title)]));
  addOptions(form.elements.algo, vocab.algorithms.map((a) => [a.id, algorithmLabel(vocab, a.id)]));
  addOptions(form.elements.outcome, vocab.outcomes.map((o) => [o, o]));
  for (const name of FILTERS) {
    if (query.get(name)) form.elements[name].value = query.get(name);
  }
  form.addEventListener("change", () => load(vocab));
  await load(vocab);
}

init();
