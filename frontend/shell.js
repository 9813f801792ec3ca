// The header every page shares, rendered into its <header id="shell" data-page="...">: the
// brand, the language buttons where the page speaks every language, and the page's links.
// startPage() also sets what the page's requests do on a 401, loads the vocabulary and the
// strings, and returns the vocabulary.

import { configure, post } from "/static/api.js";
import { locale, preferredLocale, setLocale } from "/static/i18n.js";
import { vocabulary } from "/static/vocabulary.js";

export const LOGIN_URL = "/dashboard/login";
export const DASHBOARD_URL = "/dashboard";
const ICON = "/static/favicon.svg";

async function logOut() {
  try {
    await post("/api/auth/logout", undefined, { loginUrl: false });
  } finally {
    location.assign(LOGIN_URL);
  }
}

// Each link or button: the i18n key of its text and the English shown while the store lacks it.
const DASHBOARD_NAV = [
  { href: "/replays", key: "shell.nav.replays", text: "Replays" },
  { href: "/api/agreement/export.csv", key: "shell.nav.answers_csv", text: "Answers CSV" },
  { id: "bundle", href: "/api/agreement/bundle.zip", key: "shell.nav.bundle", text: "Study bundle" },
  { id: "logout", action: logOut, key: "shell.nav.logout", text: "Log out" },
];
const REPLAYS_TITLE = { key: "shell.replays", text: "replays" };

/** Per page: the brand's subtitle and link, whether it offers every language (its text is in
 * the i18n store), whether it is for researchers only (a 401 sends to the login), its links. */
const PAGES = {
  survey: { languages: true },
  replays: { subtitle: REPLAYS_TITLE, home: "/replays" },
  replay: { subtitle: REPLAYS_TITLE, home: "/replays" },
  login: { subtitle: { key: "shell.researchers", text: "researchers" } },
  dashboard: { subtitle: { key: "shell.dashboard", text: "agreement dashboard" }, researcher: true,
    nav: DASHBOARD_NAV },
};

function element(tag, { dataset = {}, attributes = {}, ...properties }, ...children) {
  const el = Object.assign(document.createElement(tag), properties);
  Object.assign(el.dataset, dataset);
  for (const [name, value] of Object.entries(attributes)) el.setAttribute(name, value);
  el.append(...children);
  return el;
}

const translatable = ({ key, text }) => element("span", { textContent: text, dataset: { i18n: key } });

function brand(page) {
  const name = translatable({ key: "brand", text: "Dilemma Lab" });
  const parts = page.subtitle ? [name, " — ", translatable(page.subtitle)] : [name];
  return page.home ? element("a", { className: "brand", href: page.home }, ...parts)
    : element("span", { className: "brand" }, ...parts);
}

function languageButtons(languages, current, onChange) {
  const nav = element("nav", { attributes: { "aria-label": "Language" } });
  const press = (lang) => nav.querySelectorAll("button").forEach((b) =>
    b.setAttribute("aria-pressed", String(b.dataset.lang === lang)));
  for (const lang of languages) {
    const name = new Intl.DisplayNames([lang], { type: "language" }).of(lang);
    const button = element("button", { type: "button", className: "lang", lang, textContent: name,
      dataset: { lang } });
    button.addEventListener("click", async () => {
      await setLocale(lang, { remember: true });
      press(locale);  // the language last asked for, should two clicks cross
      if (onChange && locale === lang) await onChange(lang);
    });
    nav.append(button);
  }
  press(current);
  document.addEventListener("localechange", () => press(locale));  // set by the page, too
  return nav;
}

function links(items) {
  const nav = element("nav", { attributes: { "aria-label": "Pages" } });
  items.forEach((item, index) => {
    if (index) nav.append(" · ");
    const control = item.action
      ? element("button", { type: "button", className: "lang" }, translatable(item))
      : element("a", { href: item.href }, translatable(item));
    if (item.id) control.id = item.id;
    if (item.action) control.addEventListener("click", item.action);
    nav.append(control);
  });
  return nav;
}

// Set before the page has loaded, so the browser asks for no /favicon.ico.
document.head.append(element("link", { rel: "icon", href: ICON, type: "image/svg+xml" }));

/**
 * Renders the shell and readies the page: returns the vocabulary once the page's strings are
 * loaded. `onLocaleChange(lang)`: called after a language button switched the strings.
 */
export async function startPage({ onLocaleChange } = {}) {
  const header = document.getElementById("shell");
  const page = PAGES[header.dataset.page];
  configure({ loginUrl: page.researcher ? LOGIN_URL : null });
  const vocab = await vocabulary();
  const lang = page.languages ? preferredLocale(vocab.languages) : vocab.languages[0];
  header.replaceChildren(brand(page));
  if (page.languages) header.append(languageButtons(vocab.languages, lang, onLocaleChange));
  if (page.nav) header.append(links(page.nav));
  await setLocale(lang);
  return vocab;
}
