// The legend under a scene's picture, in the page's language: what each colour and mark of the
// picture is (drawn in the palette the picture and the replays share). Every entry is a swatch
// and words: the colour is never the only cue.
//
// It reads the public catalog (GET /api/catalog, fetched once per page): a scenario's `objects`
// (kind, label, people) and `ego.speed_kmh`.

import { ApiError, get } from "/static/api.js";
import { format, localised, t } from "/static/i18n.js";
import { vocabulary } from "/static/vocabulary.js";

let catalogOnce = null;
const latest = new WeakMap();  // container -> the call that fills it (a later call wins)

/** The public catalog, fetched once per page (asked again after a failure). */
function catalog() {
  catalogOnce ??= get("/api/catalog", { loginUrl: false }).catch((error) => {
    catalogOnce = null;
    throw error;
  });
  return catalogOnce;
}

// A speed as the picture writes it: whole km/h without decimals, else one.
function speedText(kmh) {
  const rounded = Math.round(kmh * 10) / 10;
  return Number.isInteger(rounded) ? String(rounded) : rounded.toFixed(1);
}

function entry(colour, shape, text) {
  const item = document.createElement("li");
  item.className = "legend-entry";
  const swatch = document.createElement("span");
  swatch.className = `legend-swatch legend-swatch-${shape}`;
  swatch.style.backgroundColor = colour;
  swatch.setAttribute("aria-hidden", "true");
  const words = document.createElement("span");
  words.className = "legend-text";
  words.textContent = text;
  item.append(swatch, words);
  return item;
}

function entries(scenario, vocab) {
  const colours = vocab.colours ?? {};
  const colour = (name) => colours[name] ?? colours.other ?? "#646464";
  const speed = format("legend.ego", { speed: speedText(scenario.ego.speed_kmh) });
  const items = [entry(colour("ego"), "car", speed)];
  for (const object of scenario.objects) {
    let text = localised(object.label) ?? object.kind;
    if (object.people > 1) text += " " + format("legend.people", { n: object.people });
    items.push(entry(colour(object.kind), object.kind === "pedestrian" ? "round" : "box", text));
  }
  items.push(entry(colour("wall"), "wall", t("legend.walls")));
  return items;
}

/** Fills `container` with the legend of catalog scenario `scenarioId` (empty when unknown). */
export async function renderLegend(container, scenarioId) {
  const call = {};
  latest.set(container, call);
  container.replaceChildren();
  container.dataset.scenario = scenarioId ?? "";
  if (!scenarioId) return;
  let scenarios;
  let vocab;
  try {
    [scenarios, vocab] = await Promise.all([catalog(), vocabulary()]);
  } catch (error) {  // the legend helps; the survey goes on without it
    if (!(error instanceof ApiError) && !(error instanceof TypeError)) throw error;
    console.warn("scene legend unavailable:", error);
    return;
  }
  if (latest.get(container) !== call) return;  // another scenario (or language) asked meanwhile
  const scenario = (scenarios ?? []).find((s) => s.id === scenarioId);
  if (!scenario) return;
  const list = document.createElement("ul");
  list.className = "legend-list";
  list.setAttribute("aria-label", t("legend.title"));
  list.append(...entries(scenario, vocab));
  container.replaceChildren(list);
}
