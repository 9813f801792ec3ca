// Every page's one way to the server: JSON in and out, the server's `detail` as the error
// message, a login redirect on 401 where a page asks for one, retries with exponential backoff
// on network errors and 503 (Retry-After honoured), and polling that pauses while the tab is
// hidden.

const RETRIES = 4;
const BACKOFF_MS = 500;
const BACKOFF_CAP_MS = 8000;
const UNAVAILABLE = 503;
const UNAUTHORIZED = 401;

const pageDefaults = { loginUrl: null };

/** A refused request: `message` is the server's `detail`, `status` its HTTP status, `data` the
 * whole JSON body. */
export class ApiError extends Error {
  constructor(status, message, data) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.data = data;
  }
}

/** Page-wide defaults. `loginUrl`: where a 401 sends the browser (researcher pages); null
 * (the default) makes a 401 an ApiError like any other status. */
export function configure({ loginUrl = null } = {}) {
  pageDefaults.loginUrl = loginUrl;
}

const sleep = (ms) => new Promise((resolve) => { setTimeout(resolve, ms); });

// Retry-After is either seconds or an HTTP date; without it the delay doubles per attempt.
function retryDelay(response, attempt) {
  const header = response && response.headers.get("Retry-After");
  if (header) {
    const seconds = Number(header);
    const ms = Number.isFinite(seconds) ? seconds * 1000 : Date.parse(header) - Date.now();
    if (Number.isFinite(ms)) return Math.min(Math.max(ms, 0), BACKOFF_CAP_MS);
  }
  const backoff = Math.min(BACKOFF_MS * 2 ** attempt, BACKOFF_CAP_MS);
  return backoff / 2 + Math.random() * (backoff / 2);
}

function errorMessage(data, response) {
  if (data && typeof data.detail === "string") return data.detail;
  if (data && Array.isArray(data.detail)) return data.detail.map((e) => e.msg || String(e)).join("; ");
  return `${response.status} ${response.statusText}`.trim();
}

async function body(response) {
  const text = await response.text();
  if (!text) return null;
  try { return JSON.parse(text); } catch { return text; }
}

/**
 * One request. Resolves with the parsed JSON body (null when empty); rejects with an ApiError
 * for an error status, or with the network's TypeError once `retries` are spent.
 * options: method ("GET"), body (sent as JSON), retries (4), loginUrl (the page's; false: no
 * redirect for this call). On a 401 with a login URL the browser leaves for it and the promise
 * never settles.
 */
export async function request(path, { method = "GET", body: payload, retries = RETRIES,
  loginUrl = pageDefaults.loginUrl } = {}) {
  const init = { method, credentials: "same-origin", headers: { Accept: "application/json" } };
  if (payload !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(payload);
  }
  for (let attempt = 0; ; attempt += 1) {
    let response;
    try {
      response = await fetch(path, init);
    } catch (error) {  // offline, reset: sent again (the API's POSTs are idempotent)
      if (attempt >= retries) throw error;
      await sleep(retryDelay(null, attempt));
      continue;
    }
    if (response.status === UNAVAILABLE && attempt < retries) {
      await sleep(retryDelay(response, attempt));
      continue;
    }
    const data = await body(response);
    if (response.ok) return data;
    if (response.status === UNAUTHORIZED && loginUrl) {
      location.assign(loginUrl);
      return new Promise(() => {});
    }
    throw new ApiError(response.status, errorMessage(data, response), data);
  }
}

export const get = (path, options) => request(path, { ...options, method: "GET" });
export const post = (path, payload, options) => request(path, { ...options, method: "POST", body: payload });

/**
 * Calls `fn` now and then every `intervalMs` after the previous call settled, never two at
 * once, and not while the tab is hidden (a hidden tab that comes back is refreshed at once if
 * a call is due). An error goes to `onError` (default: the console) and polling goes on.
 * Returns { now(): call again at once (after the one running), stop() }.
 */
export function poll(fn, intervalMs, { onError = (error) => console.warn(error) } = {}) {
  let timer = null;
  let running = false;
  let again = false;
  let stopped = false;
  let lastRun = 0;
  const hidden = () => document.visibilityState === "hidden";

  function schedule(ms) {
    clearTimeout(timer);
    timer = stopped || hidden() ? null : setTimeout(run, ms);
  }
  async function run() {
    timer = null;
    if (stopped || hidden()) return;
    if (running) { again = true; return; }
    running = true;
    try { await fn(); } catch (error) { onError(error); } finally { running = false; }
    lastRun = Date.now();
    if (again) { again = false; schedule(0); } else schedule(intervalMs);
  }
  function onVisibility() {
    if (hidden()) { clearTimeout(timer); timer = null; }
    else if (!running) schedule(Math.max(0, lastRun + intervalMs - Date.now()));
  }
  document.addEventListener("visibilitychange", onVisibility);
  run();
  return {
    now() { if (running) again = true; else schedule(0); },
    stop() {
      stopped = true;
      clearTimeout(timer);
      document.removeEventListener("visibilitychange", onVisibility);
    },
  };
}
