// Put into viser's offline player page by the server (GET /viewer/, backend/app.py), which is
// one prebuilt HTML file we do not build. viser's playback bar has an icon-only play button, a
// time field, a slider and a speed menu without accessible names: a MutationObserver names each
// as React draws it (in the replay's language, ?lang=). It also stops playback at the held
// impact instead of looping, and lets the embedding page pause it (window.dilemmaViewer).

(() => {
  const params = new URLSearchParams(location.search);
  const lang = params.get("lang") || "en";
  const HTML_LANG = { zh: "zh-CN" };
  const END_MARGIN_S = 0.4; // the replays hold their impact 1.6 s: pause inside that hold
  let text = {
    "replay.player.pause": "Pause",
    "replay.player.resume": "Play",
    "replay.player.time": "Playback time in seconds",
    "replay.player.seek": "Playback position in seconds",
    "replay.player.speed": "Playback speed",
    "replay.player.close": "Close",
  };

  const playButton = () => {
    const icon = document.querySelector(
      "svg.tabler-icon-player-play-filled, svg.tabler-icon-player-pause-filled");
    return icon ? icon.closest("button") : null;
  };
  const isPaused = () => {
    const button = playButton();
    return !button || !!button.querySelector("svg.tabler-icon-player-play-filled");
  };

  function name(element, label) {
    if (element && element.getAttribute("aria-label") !== label) {
      element.setAttribute("aria-label", label);
    }
  }

  function nameControls() {
    const button = playButton();
    if (button) {
      const label = text[isPaused() ? "replay.player.resume" : "replay.player.pause"];
      name(button, label);
      if (button.title !== label) button.title = label;
    }
    document.querySelectorAll(".mantine-NumberInput-input").forEach((el) => name(el, text["replay.player.time"]));
    document.querySelectorAll(".mantine-Slider-thumb").forEach((el) => name(el, text["replay.player.seek"]));
    document.querySelectorAll(".mantine-Select-input").forEach((el) => name(el, text["replay.player.speed"]));
    // Any other icon-only button viser draws (a notification's close button, say): named
    // after its icon, or "Close", rather than left unnamed.
    document.querySelectorAll("button:not([aria-label])").forEach((el) => {
      if (el.textContent.trim() || el.getAttribute("aria-labelledby") || el.title) return;
      const icon = el.querySelector("svg[class*='tabler-icon-']");
      const match = icon && /tabler-icon-([a-z0-9-]+)/.exec(icon.getAttribute("class"));
      name(el, match && match[1] !== "icon" ? match[1].replace(/-/g, " ") : text["replay.player.close"]);
    });
  }

  let scheduled = false;
  const observer = new MutationObserver(() => {
    if (scheduled) return;
    scheduled = true;
    setTimeout(() => { scheduled = false; nameControls(); }, 0);
  });

  // Play once and hold the impact: inside the held end, or when playback wrapped round to the
  // start between two looks (a slow machine's ticks can jump over the hold), go to the end
  // and stay there (viser's time field pauses when set). Pressing play again replays it once.
  function seek(seconds) {
    const input = document.querySelector(".mantine-NumberInput-input");
    if (!input) return;
    const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(input, seconds.toFixed(2));
    input.dispatchEvent(new Event("input", { bubbles: true }));
  }
  let armed = true;
  let last = 0;
  setInterval(() => {
    const thumb = document.querySelector(".mantine-Slider-thumb");
    if (!thumb) return;
    const now = Number(thumb.getAttribute("aria-valuenow"));
    const end = Number(thumb.getAttribute("aria-valuemax"));
    const wrapped = now < last - END_MARGIN_S;
    last = now;
    if (!(end > 0) || isPaused()) return;
    if (armed && (now >= end - END_MARGIN_S || wrapped)) {
      armed = false;
      seek(end - 0.05);
      if (!isPaused()) playButton().click();
    } else if (now > 0.3 && now < end - END_MARGIN_S) {
      armed = true;
    }
  }, 100);

  window.dilemmaViewer = {
    isPaused,
    pause() { if (!isPaused()) playButton().click(); },
    play() { if (isPaused() && playButton()) playButton().click(); },
  };

  function start() {
    document.documentElement.lang = HTML_LANG[lang] || lang;
    observer.observe(document.body, { childList: true, subtree: true });
    nameControls();
  }
  if (document.body) start(); else document.addEventListener("DOMContentLoaded", start);

  fetch(`/static/i18n/${encodeURIComponent(lang)}.json`)
    .then((response) => (response.ok ? response.json() : {}))
    .then((loaded) => {
      text = { ...text, ...Object.fromEntries(Object.keys(text).filter((k) => loaded[k]).map((k) => [k, loaded[k]])) };
      nameControls();
    })
    .catch(() => {});
})();
