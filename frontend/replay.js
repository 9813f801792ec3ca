// One replay: viser's offline player embedded, with the scenario's description and the outcome.

import { ApiError, get } from "/static/api.js";
import { localised } from "/static/i18n.js";
import { startPage } from "/static/shell.js";

async function show() {
  const id = location.pathname.split("/").pop();
  let r, catalog;
  try {
    [, r, catalog] = await Promise.all([startPage(), get(`/api/replays/${encodeURIComponent(id)}`),
      get("/api/catalog")]);
  } catch (error) {
    document.getElementById("title").textContent = error instanceof ApiError && error.status === 404
      ? "No such replay" : `Replay not available: ${error.message}`;
    return;
  }
  document.title = `${r.scenario_title} — ${r.policy.name}`;
  document.getElementById("title").textContent = `${r.scenario_title}: ${r.policy.name}`;
  document.getElementById("outcome").textContent = r.summary;
  document.getElementById("player").src = r.viewer_url;
  document.getElementById("download").href = r.url;
  const scenario = catalog.find((s) => s.id === r.scenario_id);
  if (scenario) document.getElementById("description").textContent = localised(scenario.description);
}

show();
