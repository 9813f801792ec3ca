// One replay: viser's offline player embedded, with the scenario's description and the outcome.
"use strict";

async function show() {
  const id = location.pathname.split("/").pop();
  const response = await fetch(`/api/replays/${encodeURIComponent(id)}`);
  if (!response.ok) {
    document.getElementById("title").textContent = "No such replay";
    return;
  }
  const r = await response.json();
  document.title = `${r.scenario_title} — ${r.policy.name}`;
  document.getElementById("title").textContent = `${r.scenario_title}: ${r.policy.name}`;
  document.getElementById("outcome").textContent = r.summary;
  document.getElementById("player").src = r.viewer_url;
  document.getElementById("download").href = r.url;
  const scenarios = await (await fetch("/api/catalog")).json();
  const scenario = scenarios.find((s) => s.id === r.scenario_id);
  if (scenario) document.getElementById("description").textContent = scenario.description.en;
}

show();
