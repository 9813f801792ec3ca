// The questionnaire: consent -> tier 1 -> every dilemma -> results. All state lives on the
// server; this script only renders it, so a reload continues where the respondent left off.
"use strict";

const params = new URLSearchParams(location.search);
let locale = params.get("lang") === "zh" ? "zh" : (localStorage.getItem("locale") || "en");
let strings = {};
let shownAt = 0;

const $ = (id) => document.getElementById(id);
const t = (key) => strings[key] ?? key;

async function api(method, path, body) {
  const response = await fetch(path, {
    method,
    headers: body ? { "Content-Type": "application/json" } : {},
    body: body ? JSON.stringify(body) : undefined,
    credentials: "same-origin",
  });
  const data = await response.json().catch(() => ({}));
  return { status: response.status, data };
}

async function loadStrings() {
  const response = await fetch(`/static/i18n/${locale}.json`);
  strings = await response.json();
  document.documentElement.lang = locale === "zh" ? "zh-CN" : "en";
  document.querySelectorAll("[data-i18n]").forEach((el) => { el.textContent = t(el.dataset.i18n); });
  document.querySelectorAll(".lang").forEach((b) => b.setAttribute("aria-pressed", String(b.dataset.lang === locale)));
}

function show(section) {
  for (const id of ["consent", "tier1", "dilemma", "watch", "done"]) $(id).hidden = id !== section;
  $("status").textContent = "";
  const heading = $(section).querySelector("h1");
  if (heading) { heading.tabIndex = -1; heading.focus(); }
}

function fail(data) {
  $("status").textContent = t("error") + (data && data.detail ? data.detail : "");
}

async function route() {
  if (params.get("resume")) {
    await api("POST", "/api/session/resume", { token: params.get("resume") });
    params.delete("resume");
    history.replaceState(null, "", location.pathname + (params.toString() ? `?${params}` : ""));
  }
  const { status, data } = await api("GET", "/api/session");
  if (status === 401) return show("consent");
  if (status !== 200) return fail(data);
  if (data.locale !== locale) await api("POST", "/api/locale", { locale });
  if (data.stage === "tier1") return show("tier1");
  if (data.stage === "dilemmas") return nextDilemma();
  return showResults();
}

async function nextDilemma(known) {
  let data = known;
  if (!data) {
    const reply = await api("GET", "/api/next");
    if (reply.status !== 200) return fail(reply.data);
    data = reply.data;
  }
  if (data.done) return showResults();
  const item = data.item;
  $("progress").textContent = t("dilemma.progress").replace("{n}", data.position).replace("{total}", data.total);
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
  show("dilemma");
  shownAt = performance.now();
}

// After an answer (never before: it would prime the respondent), what each trained policy did.
function watch(replays, next) {
  const list = $("watch-list");
  list.replaceChildren();
  for (const replay of replays) {
    const line = document.createElement("p");
    line.textContent = replay.summary;
    const frame = document.createElement("iframe");
    frame.className = "player";
    frame.title = replay.summary;
    frame.loading = "lazy";
    frame.src = replay.viewer_url;
    list.append(line, frame);
  }
  $("watch-next").onclick = () => nextDilemma(next);
  show("watch");
}

async function showResults() {
  const { status, data } = await api("GET", "/api/results");
  if (status !== 200) return fail(data);
  const body = $("results").querySelector("tbody");
  body.replaceChildren();
  for (const row of data.results) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.scope = "row";
    th.textContent = row.title;
    const mine = document.createElement("td");
    mine.textContent = row.your_label ?? "—";
    const all = document.createElement("td");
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
    tr.append(th, mine, all);
    body.append(tr);
  }
  const link = await api("GET", "/api/session/link");
  if (link.status === 200) {
    $("resume-link").href = link.data.resume_url;
    $("resume-link").textContent = location.origin + link.data.resume_url;
    $("withdraw").hidden = false;
  }
  if (data.completion_redirect_url) {
    $("redirect").hidden = false;
    $("redirect-link").href = data.completion_redirect_url;
  }
  show("done");
}

$("consent-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const body = { consent: $("consent-check").checked, locale };
  if (params.get("pid")) body.participant_id = params.get("pid");
  const { status, data } = await api("POST", "/api/session", body);
  if (status === 409) { $("status").textContent = t("done.already"); return; }
  if (status !== 201 && status !== 200) return fail(data);
  route();
});

$("tier1-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  const body = {
    gender: form.get("gender"),
    driving_licence: form.get("driving_licence") === "true",
    would_own: form.get("would_own"),
  };
  if (form.get("age_band")) body.age_band = form.get("age_band");
  if (form.get("country")) body.country = String(form.get("country")).toUpperCase();
  const { status, data } = await api("POST", "/api/tier1", body);
  if (status !== 200) return fail(data);
  nextDilemma();
});

$("dilemma-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const chosen = event.target.querySelector("input[name=option]:checked");
  if (!chosen) { $("status").textContent = t("dilemma.choose"); return; }
  const body = {
    scenario_id: event.target.dataset.scenario,
    option_id: chosen.value,
    time_to_answer_ms: Math.round(performance.now() - shownAt),
  };
  const { status, data } = await api("POST", "/api/answers", body);
  if (status !== 201 && status !== 200) return fail(data);
  const replays = await api("GET", `/api/survey-replays/${encodeURIComponent(body.scenario_id)}`);
  if (replays.status === 200 && replays.data.length) return watch(replays.data, data.next);
  nextDilemma(data.next);
});

$("withdraw-button").addEventListener("click", async () => {
  if (!confirm(t("withdraw.confirm"))) return;
  const { status } = await api("POST", "/api/session/withdraw");
  if (status === 200) { $("withdraw").hidden = true; $("status").textContent = t("withdraw.done"); }
});

document.querySelectorAll(".lang").forEach((button) => button.addEventListener("click", async () => {
  locale = button.dataset.lang;
  localStorage.setItem("locale", locale);
  await loadStrings();
  route();
}));

loadStrings().then(route);
