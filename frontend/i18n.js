// The pages' strings, one JSON file per language (/static/i18n/<lang>.json, from
// dilemma_contract/i18n/). A key the store lacks keeps the text the element was written with.

import { get } from "/static/api.js";

const STORED_LOCALE = "locale";
const HTML_LANG = { zh: "zh-CN" };  // the script Chinese is written in here: simplified

let strings = {};
let requested = null;  // the language last asked for
export let locale = null;

/** The string `key` in the current language, else `fallback`, else the key itself. */
export function t(key, fallback) {
  return strings[key] ?? fallback ?? key;
}

/** t(key) with every `{name}` replaced by values[name]. */
export function format(key, values, fallback) {
  return t(key, fallback).replace(/\{(\w+)\}/g, (whole, name) => (name in values ? values[name] : whole));
}

/** A label in the current language from a {lang: text} object (the vocabulary's, the
 * catalog's), else its first language. */
export function localised(texts) {
  if (!texts || typeof texts !== "object") return texts;
  return texts[locale] ?? Object.values(texts)[0];
}

/** The language this browser was explicitly given (?lang=, else one chosen before with a
 * language button), or null: a page in the first language offered only by default. */
export function explicitLocale(languages) {
  const asked = new URLSearchParams(location.search).get("lang");
  const stored = localStorage.getItem(STORED_LOCALE);
  return [asked, stored].find((lang) => languages.includes(lang)) ?? null;
}

/** The language a page opens in: ?lang=, else the one chosen before, else the first offered. */
export function preferredLocale(languages) {
  return explicitLocale(languages) ?? languages[0];
}

/** Every [data-i18n] element under `root` gets its string; where the store lacks the key, the
 * text the element had at first (else the key). */
export function translate(root = document) {
  root.querySelectorAll("[data-i18n]").forEach((el) => {
    el.dataset.i18nFallback ??= el.textContent;
    el.textContent = t(el.dataset.i18n, el.dataset.i18nFallback || undefined);
  });
}

/** Loads a language's strings and translates the page (unless another language was asked for
 * meanwhile: the last asked wins). `remember`: keep it for later visits (an explicit choice).
 * Then the document gets a "localechange" event (the header's buttons follow it). */
export async function setLocale(lang, { remember = false } = {}) {
  requested = lang;
  const loaded = await get(`/static/i18n/${encodeURIComponent(lang)}.json`);
  if (requested !== lang) return;
  strings = loaded;
  locale = lang;
  if (remember) localStorage.setItem(STORED_LOCALE, lang);
  document.documentElement.lang = HTML_LANG[lang] ?? lang;
  translate();
  document.dispatchEvent(new CustomEvent("localechange", { detail: { locale: lang } }));
}
