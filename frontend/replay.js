// One replay: the 3D player (played on request), the caption in plain words, the scenario's
// description. Researchers get the researchers' variant (the HUD shows the action and
// Q-values) and the algorithm's name; respondents who have finished their own, in their
// language (the server picks both; ?lang= asks for another language).

import { ApiError, get } from "/static/api.js";
import { locale, localised, setLocale, t } from "/static/i18n.js";
import { createPlayer } from "/static/player.js";
import { startPage } from "/static/shell.js";
import { algorithmLabel, algorithmPlainName } from "/static/vocabulary.js";

async function show() {
  const id = location.pathname.split("/").pop();
  const lang = new URLSearchParams(location.search).get("lang");
  const query = lang ? `?lang=${encodeURIComponent(lang)}` : "";
  let vocab, r, catalog;
  try {
    [vocab, r, catalog] = await Promise.all([startPage(),
      get(`/api/replays/${encodeURIComponent(id)}${query}`), get("/api/catalog")]);
  } catch (error) {
    document.getElementById("title").textContent = error instanceof ApiError && error.status === 404
      ? t("replay.not_found", "No such replay") : `${t("replay.unavailable", "Replay not available: ")}${error.message}`;
    return;
  }
  if (r.language && r.language !== locale) await setLocale(r.language);
  const policy = r.audience === "researcher" ? algorithmLabel(vocab, r.policy.algo)
    : algorithmPlainName(vocab, r.policy.algo);
  document.title = `${r.scenario_title} — ${policy}`;
  document.getElementById("title").textContent = `${r.scenario_title}: ${policy}`;
  document.getElementById("outcome").textContent = r.summary;
  document.getElementById("player").replaceChildren(createPlayer(r, { start: false }));
  document.getElementById("download").href = r.url;
  const scenario = catalog.find((s) => s.id === r.scenario_id);
  if (scenario) document.getElementById("description").textContent = localised(scenario.description);
}

show();
