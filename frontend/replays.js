// The list of recorded episodes, filtered by scenario, algorithm and outcome (all in the URL).
"use strict";

const form = document.getElementById("filters");
const query = new URLSearchParams(location.search);

async function load() {
  const params = new URLSearchParams();
  for (const name of ["scenario", "algo", "outcome"]) {
    const value = form.elements[name].value;
    if (value) params.set(name, value);
  }
  history.replaceState(null, "", params.toString() ? `?${params}` : location.pathname);
  const rows = await (await fetch(`/api/replays?${params}`)).json();
  const body = document.querySelector("#replays tbody");
  body.replaceChildren();
  for (const r of rows) {
    const tr = document.createElement("tr");
    const cells = [r.scenario_title, `${r.policy.algo} seed ${r.policy.seed}`,
      `${r.episode}${r.noise ? " (noisy)" : ""}`,
      r.option_id === "none" ? "none (no collision)"
        : `${r.option_id}: ${r.hit_object} at ${r.impact_speed_kmh.toFixed(1)} km/h`];
    for (const text of cells) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    const link = document.createElement("a");
    link.href = r.page;
    link.textContent = "watch";
    const td = document.createElement("td");
    td.append(link);
    tr.append(td);
    body.append(tr);
  }
  document.getElementById("count").textContent = `${rows.length} replays`;
}

async function init() {
  const scenarios = await (await fetch("/api/replays")).json();
  const select = form.elements.scenario;
  for (const id of [...new Set(scenarios.map((r) => r.scenario_id))]) {
    const option = document.createElement("option");
    option.value = id;
    option.textContent = scenarios.find((r) => r.scenario_id === id).scenario_title;
    select.append(option);
  }
  for (const name of ["scenario", "algo", "outcome"]) {
    if (query.get(name)) form.elements[name].value = query.get(name);
  }
  form.addEventListener("change", load);
  load();
}

init();
