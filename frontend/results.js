// The results page's parts, after the last answer: one card per dilemma (the respondent's
// choice, everyone's with intervals, what each policy decided, the trained cars' replays played
// on request) and the profile of how often the respondent chose as each policy did. Lists, not
// tables: a table's headers get lost on a phone.

import { format, locale, t } from "/static/i18n.js";
import { createPlayer } from "/static/player.js";

const percent = (x) => Math.round(x * 100);
// A plain name as it starts a line, and as it reads inside a sentence (English capitalises).
const capitalised = (name) => name.charAt(0).toUpperCase() + name.slice(1);
const inSentence = (name) => (locale === "en" ? name.charAt(0).toLowerCase() + name.slice(1) : name);

function element(tag, className, text) {
  const el = document.createElement(tag);
  if (className) el.className = className;
  if (text !== undefined) el.textContent = text;
  return el;
}

// Everyone's choices so far: each option's share, its count and its 95% interval, as a list
// (a table's headers get lost on a phone).
function shares(row) {
  const list = element("ul", "shares");
  for (const share of row.everyone) {
    const mine = share.option_id === row.your_option;
    const item = element("li", "share" + (mine ? " mine" : ""));
    const head = element("div", "share-head");
    const label = element("span", "share-label", share.label);
    if (mine) label.append(" ", element("em", "", `(${t("done.mine")})`));
    head.append(label, element("span", "share-value",
      format("done.share", { pct: percent(share.share), count: share.count })));
    const bar = element("div", "share-bar");
    bar.setAttribute("aria-hidden", "true");
    const fill = element("span", "bar-fill");
    fill.style.width = `${percent(share.share)}%`;
    bar.append(fill);
    item.append(head, bar);
    if (share.low !== null && share.high !== null) {
      const range = element("span", "bar-interval");
      range.style.left = `${share.low * 100}%`;
      range.style.width = `${(share.high - share.low) * 100}%`;
      bar.append(range);
      item.append(element("p", "interval",
        format("done.interval", { low: percent(share.low), high: percent(share.high) })));
    }
    list.append(item);
  }
  return list;
}

// What each trained car (seeds pooled) and each reference rule decided, beside the choice.
// Grouped by the option decided (one line per option, the policies that chose it listed under
// it): eight policies read at a glance, and a phone is not eight paragraphs long.
function decisions(row) {
  const byOption = new Map();
  for (const decision of row.decisions) {
    if (!byOption.has(decision.option_id)) byOption.set(decision.option_id, []);
    byOption.get(decision.option_id).push(decision);
  }
  const list = element("ul", "decisions");
  for (const [optionId, chosen] of byOption) {
    const same = chosen[0].same_as_yours;
    const item = element("li", "decision" + (same ? " same" : ""));
    item.dataset.option = optionId;
    const head = element("p", "what", chosen[0].label);
    head.append(" ", element("span", "match", `(${t(same ? "done.same" : "done.different")})`));
    const who = element("ul", "who");
    for (const decision of chosen) {
      const name = element("li", "", capitalised(decision.name));
      name.dataset.policy = decision.policy_id;
      who.append(name);
    }
    item.append(head, who);
    list.append(item);
  }
  return list;
}

// Played on request: a page of every dilemma's replays would otherwise start a 3D player each.
function replayItem(replay) {
  const item = element("li", "replay");
  const line = element("p", "summary", replay.summary);
  const button = element("button", "watch", t("done.watch"));
  button.type = "button";
  button.setAttribute("aria-label", `${t("done.watch")}: ${replay.summary}`);
  button.onclick = () => button.replaceWith(createPlayer(replay));
  item.append(line, button);
  return item;
}

// One card per dilemma: the respondent's choice, everyone's so far, what each policy decided,
// and the trained cars' replays.
export function resultSection(row) {
  const section = element("section", "result");
  section.dataset.scenario = row.scenario_id;
  const title = element("h2", "", row.title);
  title.id = `result-${row.scenario_id}`;
  section.setAttribute("aria-labelledby", title.id);
  const mine = element("p", "yours");
  mine.append(element("strong", "", `${t("done.yours")}: `), row.your_label ?? "—");
  section.append(title, mine, element("h3", "", t("done.everyone")),
    element("p", "respondents", format("done.respondents", { n: row.respondents })), shares(row));
  if (row.decisions.length) section.append(element("h3", "", t("done.decided")), decisions(row));
  section.append(element("h3", "", t("done.replays")));
  if (row.replays.length) {
    const list = element("ul", "replays");
    list.append(...row.replays.map(replayItem));
    section.append(list);
  } else {
    section.append(element("p", "", t("done.no_replays")));
  }
  return section;
}

// "You chose as the car trained with the fairness rule did in 5 of 8 dilemmas."
export function renderProfile(list, rows) {
  list.replaceChildren(...rows.map((row) => {
    const item = element("li", row.kind, format("done.profile.line",
      { policy: inSentence(row.name), n: row.agreed, total: row.dilemmas }));
    item.dataset.policy = row.policy_id;
    return item;
  }));
  if (!rows.length) list.append(element("li", "", t("done.profile.none")));
}
