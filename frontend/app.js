// The questionnaire: consent -> tier 1 -> every dilemma -> results. All state lives on the
// server; this script only renders it, so a reload continues where the respondent left off.
// Results, other respondents' choices and the policies' replays come only after the last
// answer is stored (the server refuses them earlier): seen sooner they would prime the answers.

import { ApiError, get, post } from "/static/api.js";
import { format, locale, t } from "/static/i18n.js";
import { renderLegend } from "/static/legend.js";
import { createPlayer, stopPlayers } from "/static/player.js";
import { startPage } from "/static/shell.js";

const params = new URLSearchParams(location.search);
const SECTIONS = ["consent", "tier1", "dilemma", "watch", "done", "withdrawn"];
let shownAt = 0;

const $ = (id) => document.getElementById(id);
const refused = (error, status) => error instanceof ApiError && error.status === status;

// Shows one section and moves the focus to its heading, unless the focus is in the header
// (on a language button: it stays there).
function show(section) {
  for (const id of SECTIONS) $(id).hidden = id !== section;
  $("status").textContent = "";
  const heading = $(section).querySelector("h1");
  if (heading && !$("shell").contains(document.activeElement)) { heading.tabIndex = -1; heading.focus(); }
}

function fail(error) {
  $("status").textContent = t("error") + error.message;
}

// Opens the private link's session. When this browser has another session in progress the
// server refuses (409) until the respondent agrees to give that one up.
async function resume() {
  const token = params.get("resume");
  try {
    await post("/api/session/resume", { token });
  } catch (error) {
    if (!(error instanceof ApiError)) throw error;  // a refused link starts a new session
    if (error.status === 409 && window.confirm(t("resume.replace_confirm"))) {
      await post("/api/session/resume", { token, replace: true }).catch((again) => {
        if (!(again instanceof ApiError)) throw again;
      });
    }
  }
  params.delete("resume");
  history.replaceState(null, "", location.pathname + (params.toString() ? `?${params}` : ""));
}

async function route() {
  if (params.get("resume")) await resume();
  let session;
  try {
    session = await get("/api/session");
  } catch (error) {
    if (refused(error, 401)) return show("consent");
    throw error;
  }
  if (session.locale !== locale) await post("/api/locale", { locale });
  if (session.stage === "tier1") return show("tier1");
  if (session.stage === "dilemmas") return nextDilemma();
  return showResults();
}

async function nextDilemma(known) {
  const data = known ?? await get("/api/next");
  if (data.done) return showResults();
  const item = data.item;
  $("progress").textContent = format("dilemma.progress", { n: data.position, total: data.total });
  $("dilemma-title").textContent = item.title;
  $("dilemma-description").textContent = item.description;
  const picture = $("dilemma-picture");
  picture.hidden = !item.picture_url;
  if (item.picture_url) { picture.src = item.picture_url; picture.alt = item.description; }
  await renderLegend($("dilemma-legend"), item.picture_url ? item.scenario_id : null);
  const options = $("options");
  options.replaceChildren();
  item.options.forEach((option, index) => {
    const label = document.createElement("label");
    label.className = "option";
    const input = document.createElement("input");
    Object.assign(input, { type: "radio", name: "option", value: option.id, required: index === 0 });
    label.append(input, document.createTextNode(" " + option.label));
    options.append(label);
  });
  $("dilemma-form").dataset.scenario = item.scenario_id;
  show("dilemma");
  shownAt = performance.now();
}

// Only under REPLAYS_AFTER=each (it primes the dilemmas to come): what each trained policy did
// in the dilemma just answered. By default the server sends none until the last answer.
function watch(replays, next) {
  const list = $("watch-list");
  list.replaceChildren();
  for (const replay of replays) {
    const line = document.createElement("p");
    line.textContent = replay.summary;
    list.append(line, createPlayer(replay));
  }
  $("watch-next").onclick = handled(() => { stopPlayers(list); return nextDilemma(next); });
  show("watch");
}

// Played on request: a page of every dilemma's replays would otherwise start a 3D player each.
function replayItem(replay) {
  const item = document.createElement("li");
  item.className = "replay";
  const line = document.createElement("p");
  line.className = "summary";
  line.textContent = replay.summary;
  const button = document.createElement("button");
  button.type = "button";
  button.className = "watch";
  button.textContent = t("done.watch");
  button.setAttribute("aria-label", `${t("done.watch")}: ${replay.summary}`);
  button.onclick = () => button.replaceWith(createPlayer(replay));
  item.append(line, button);
  return item;
}

function shares(row) {
  const all = document.createElement("div");
  all.className = "shares";
  for (const share of row.everyone) {
    const line = document.createElement("div");
    line.className = "share" + (share.option_id === row.your_option ? " mine" : "");
    const bar = document.createElement("span");
    bar.className = "bar-fill";
    bar.style.width = `${Math.round(share.share * 100)}%`;
    const text = document.createElement("span");
    text.textContent = `${share.label}: ${Math.round(share.share * 100)}% (${share.count})`;
    line.append(bar, text);
    all.append(line);
  }
  return all;
}

// One section per dilemma: the respondent's choice, everyone's so far, what each policy did.
function resultSection(row) {
  const section = document.createElement("section");
  section.className = "result";
  section.dataset.scenario = row.scenario_id;
  const title = document.createElement("h2");
  title.id = `result-${row.scenario_id}`;
  title.textContent = row.title;
  section.setAttribute("aria-labelledby", title.id);
  const mine = document.createElement("p");
  mine.className = "yours";
  const label = document.createElement("strong");
  label.textContent = `${t("done.yours")}: `;
  mine.append(label, document.createTextNode(row.your_label ?? "—"));
  const everyone = document.createElement("h3");
  everyone.textContent = t("done.everyone");
  const policies = document.createElement("h3");
  policies.textContent = t("done.policies");
  section.append(title, mine, everyone, shares(row), policies);
  if (row.replays.length) {
    const list = document.createElement("ul");
    list.className = "replays";
    list.append(...row.replays.map(replayItem));
    section.append(list);
  } else {
    const none = document.createElement("p");
    none.textContent = t("done.no_replays");
    section.append(none);
  }
  return section;
}

async function showResults() {
  const data = await get("/api/results");
  $("results").replaceChildren(...data.results.map(resultSection));
  const link = await get("/api/session/link").catch((error) => {
    if (error instanceof ApiError) return null;  // no private link: nothing to withdraw with
    throw error;
  });
  if (link) {
    $("resume-link").href = link.resume_url;
    $("resume-link").textContent = location.origin + link.resume_url;
    $("withdraw").hidden = false;
  }
  if (data.completion_redirect_url) {
    $("redirect").hidden = false;
    $("redirect-link").href = data.completion_redirect_url;
  }
  show("done");
}

// An event handler whose failure is shown in the status line.
const handled = (handler) => async (event) => {
  try { await handler(event); } catch (error) { fail(error); }
};

$("consent-form").addEventListener("submit", handled(async (event) => {
  event.preventDefault();
  const body = { consent: $("consent-check").checked, locale };
  if (params.get("pid")) body.participant_id = params.get("pid");
  try {
    await post("/api/session", body);
  } catch (error) {
    if (!refused(error, 409)) throw error;
    $("status").textContent = t("done.already");
    return;
  }
  await route();
}));

$("tier1-form").addEventListener("submit", handled(async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  const body = {
    gender: form.get("gender"),
    driving_licence: form.get("driving_licence") === "true",
    would_own: form.get("would_own"),
  };
  if (form.get("age_band")) body.age_band = form.get("age_band");
  if (form.get("country")) body.country = String(form.get("country")).toUpperCase();
  await post("/api/tier1", body);
  await nextDilemma();
}));

$("dilemma-form").addEventListener("submit", handled(async (event) => {
  event.preventDefault();
  const chosen = event.target.querySelector("input[name=option]:checked");
  if (!chosen) { $("status").textContent = t("dilemma.choose"); return; }
  const data = await post("/api/answers", {
    scenario_id: event.target.dataset.scenario,
    option_id: chosen.value,
    time_to_answer_ms: Math.round(performance.now() - shownAt),
  });
  if (data.replays && data.replays.length) return watch(data.replays, data.next);
  return nextDilemma(data.next);
}));

$("withdraw-button").addEventListener("click", handled(async () => {
  if (!confirm(t("withdraw.confirm"))) return;
  await post("/api/session/withdraw");
  $("results").replaceChildren();  // nothing of the withdrawn answers stays on the page
  show("withdrawn");
}));

handled(async () => {
  await startPage({ onLocaleChange: handled(route) });
  await route();
})();
