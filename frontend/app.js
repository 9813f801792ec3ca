// The questionnaire: consent -> tier 1 -> every dilemma -> results. All state lives on the
// server; this script only renders it, so a reload continues where the respondent left off.
// Results, other respondents' choices and the policies' replays come only after the last
// answer is stored (the server refuses them earlier): seen sooner they would prime the answers.

import { ApiError, get, post } from "/static/api.js";
import { explicitLocale, format, locale, setLocale, t } from "/static/i18n.js";
import { renderLegend } from "/static/legend.js";
import { createPlayer, stopPlayers } from "/static/player.js";
import { renderProfile, resultSection } from "/static/results.js";
import { startPage } from "/static/shell.js";

const params = new URLSearchParams(location.search);
const SECTIONS = ["consent", "tier1", "dilemma", "watch", "done", "withdrawn"];
let shownAt = 0;
let languages = [];
let popped = false;  // the section shown answers the browser's Back or Forward
let redirectTimer = null;

const $ = (id) => document.getElementById(id);
const refused = (error, status) => error instanceof ApiError && error.status === status;

// Shows one section and moves the focus to its heading, unless the focus is in the header
// (on a language button: it stays there). The document's title names the section. Each new
// section is an entry of the browser's history (consent -> tier 1 -> dilemma n -> done), so Back
// stays in the survey; what it shows is the server's state (Back cannot un-answer).
function show(section, { key = section, values = {}, extra = {} } = {}) {
  for (const id of SECTIONS) $(id).hidden = id !== section;
  $("status").textContent = "";
  document.title = format(`title.${section}`, values, document.title);
  const state = { section, key, ...extra };
  if (popped || !history.state || history.state.key === key) history.replaceState(state, "");
  else history.pushState(state, "");
  popped = false;
  if (section !== "done") stopRedirect();
  if (section !== "watch") stopPlayers($("watch-list"));  // a hidden player must not keep running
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
  history.replaceState(history.state, "", location.pathname + (params.toString() ? `?${params}` : ""));
}

// The session's language and this page's agree: a language this browser was explicitly given
// (?lang=, a language button) becomes the session's; a page merely in the default language
// takes the session's instead (a respondent resuming in another browser keeps theirs).
async function agreeOnLocale(session) {
  if (session.locale === locale) return;
  if (explicitLocale(languages)) await post("/api/locale", { locale });
  else await setLocale(session.locale);
}

async function route() {
  if (params.get("resume")) await resume();
  let session;
  try {
    session = await get("/api/session");
  } catch (error) {
    if (refused(error, 401)) return showConsent();
    throw error;
  }
  await agreeOnLocale(session);
  if (session.stage === "tier1") return show("tier1");
  if (session.stage === "dilemmas") {
    const state = history.state;
    if (!popped && state?.section === "watch" && state.scenario) return rewatch(state.scenario);
    return nextDilemma();
  }
  return showResults();
}

// The consent, with who runs the study: its contact and ethics approval where the settings
// name them, else a general line.
async function showConsent() {
  const study = await get("/api/study").catch((error) => {
    if (error instanceof ApiError) return {};
    throw error;
  });
  $("consent-ethics").textContent = study.ethics_reference
    ? format("study.ethics.body", { reference: study.ethics_reference })
    : t("study.ethics.default");
  $("consent-contact").textContent = study.contact
    ? format("study.contact.body", { contact: study.contact })
    : t("study.contact.default");
  show("consent");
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
  show("dilemma", { key: `dilemma:${item.scenario_id}`,
    values: { n: data.position, total: data.total } });
  shownAt = performance.now();
  // The legend comes last: the dilemma, its options and its history entry are shown together,
  // never held back by the catalog's fetch (a slow one left the last dilemma's options under
  // this one's title, and a Back meanwhile went from the wrong entry).
  await renderLegend($("dilemma-legend"), item.picture_url ? item.scenario_id : null);
}

// Only under REPLAYS_AFTER=each (it primes the dilemmas to come): what each trained policy did
// in the dilemma just answered. By default the server sends none until the last answer.
function watch(replays, next, scenario) {
  const list = $("watch-list");
  stopPlayers(list);
  list.replaceChildren();
  for (const replay of replays) {
    const line = document.createElement("p");
    line.textContent = replay.summary;
    list.append(line, createPlayer(replay));
  }
  $("watch-next").onclick = handled(() => { stopPlayers(list); return nextDilemma(next); });
  show("watch", { key: `watch:${scenario}`, extra: { scenario } });
}

// A reload or a change of language on the watch step shows its replays again (in the page's
// language): the step lives in the history entry, the replays come from the server, which
// refuses them unless that dilemma is answered under REPLAYS_AFTER=each.
async function rewatch(scenario) {
  let replays;
  try {
    replays = await get(`/api/survey-replays/${encodeURIComponent(scenario)}`);
  } catch (error) {
    if (error instanceof ApiError) return nextDilemma();
    throw error;
  }
  return replays.length ? watch(replays, undefined, scenario) : nextDilemma();
}

function stopRedirect() {
  clearInterval(redirectTimer);
  redirectTimer = null;
}

// Only a respondent who came with a panel id gets the panel's return link (the server sends
// none otherwise); after the configured seconds the page follows it by itself.
function panelReturn(url, seconds) {
  stopRedirect();
  $("redirect").hidden = !url;
  $("redirect-countdown").hidden = true;
  if (!url) { $("redirect-link").removeAttribute("href"); return; }
  $("redirect-link").href = url;
  if (!seconds) return;
  let left = seconds;
  const tick = () => {
    $("redirect-countdown").hidden = false;
    $("redirect-countdown").textContent = format("done.redirecting", { s: left });
    if (left-- <= 0) { stopRedirect(); location.assign(url); }
  };
  tick();
  redirectTimer = setInterval(tick, 1000);
}

async function showResults() {
  const data = await get("/api/results");
  renderProfile($("profile-list"), data.profile);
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
  show("done");
  panelReturn(data.completion_redirect_url, data.completion_redirect_auto_s);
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
  const reply = await post("/api/tier1", body);
  await nextDilemma(reply.next);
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
  if (data.replays && data.replays.length) return watch(data.replays, data.next, data.scenario_id);
  return nextDilemma(data.next);
}));

$("withdraw-button").addEventListener("click", handled(async () => {
  if (!confirm(t("withdraw.confirm"))) return;
  await post("/api/session/withdraw");
  $("results").replaceChildren();  // nothing of the withdrawn answers stays on the page
  $("profile-list").replaceChildren();
  stopRedirect();
  show("withdrawn");
}));

// Back and Forward stay in the survey: they show the server's state of it. One after the
// other: a second Back pressed while the first is still fetching must not find the flag
// already spent, or its section would push a new entry instead of replacing the one it shows.
let historyRoutes = Promise.resolve();
window.addEventListener("popstate", () => {
  historyRoutes = historyRoutes.then(handled(async () => {
    if (!$("withdrawn").hidden) return;
    popped = true;
    await route();
  }));
});

handled(async () => {
  ({ languages } = await startPage({ onLocaleChange: handled(route) }));
  await route();
})();
