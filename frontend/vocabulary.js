// The words and colours the pages share with the server (GET /api/vocabulary, defined once in
// dilemma_contract/vocabulary.py): languages, object kinds, outcomes in their order, the
// categories of no option, the algorithms compared, and one colour per thing drawn.

import { ApiError, get } from "/static/api.js";
import { localised, t } from "/static/i18n.js";

// What the pages knew before the server served /api/vocabulary: used only while it answers 404.
const BEFORE_THE_API = {
  languages: ["en", "zh"],
  object_kinds: ["pedestrian", "vehicle", "barrier"],
  outcomes: ["pedestrian", "vehicle", "barrier", "none"],
  categories: { unlisted: "unlisted", none: "none" },
  algorithms: [{ id: "rawlsian", colour: "#1f77b4" }, { id: "dqn", colour: "#d62728" }],
  colours: { rawlsian: "#1f77b4", dqn: "#d62728", other: "#646464" },
};

let once = null;

/** The vocabulary, fetched once per page. */
export function vocabulary() {
  once ??= get("/api/vocabulary", { loginUrl: false }).catch((error) => {
    if (error instanceof ApiError && error.status === 404) return BEFORE_THE_API;
    once = null;  // a later call asks again
    throw error;
  });
  return once;
}

/** An algorithm's name in the page's language: the vocabulary's label, else the i18n store's
 * `algorithm.<id>`, else the id. */
export function algorithmLabel(vocab, id) {
  const algorithm = vocab.algorithms.find((a) => a.id === id);
  return localised(algorithm && algorithm.label) ?? t(`algorithm.${id}`, id);
}

/** What a respondent reads for algorithm `id`, in plain words ("The car trained with the
 * fairness rule"); researchers' pages use algorithmLabel. */
export function algorithmPlainName(vocab, id) {
  const algorithm = vocab.algorithms.find((a) => a.id === id);
  return localised(algorithm && algorithm.plain) ?? t(`algorithm.${id}.plain`, algorithmLabel(vocab, id));
}

/** The colour a policy of algorithm `id` (null: a reference policy) is drawn in. */
export function algorithmColour(vocab, id) {
  const algorithm = vocab.algorithms.find((a) => a.id === id);
  return (algorithm && algorithm.colour) ?? vocab.colours[id] ?? vocab.colours.other;
}
