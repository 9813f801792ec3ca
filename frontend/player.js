// The embedded 3D replay player (viser's offline client in an iframe), shared by the survey's
// pages and the replay page. Nothing plays until asked: a player starts as a "Play" button,
// and the iframe (viser's player, which would otherwise start at once and loop) exists only
// after a click. A player scrolled off screen is paused; one that is hidden (its section left,
// "Next") or passed to stopPlayers() goes back to its button, so no hidden player keeps
// running. Inside the frame, /static/viewer-a11y.js names viser's controls and stops at the
// held impact instead of looping.

import { format, t } from "/static/i18n.js";

const boxes = new WeakMap(); // player box -> its replay

const watcher = typeof IntersectionObserver === "undefined" ? null
  : new IntersectionObserver((entries) => {
    for (const entry of entries) {
      if (entry.isIntersecting) continue;
      const box = entry.target;
      const hidden = !box.isConnected || (box.checkVisibility ? !box.checkVisibility()
        : box.offsetParent === null);
      if (hidden) stop(box);
      else pause(box);
    }
  });

function playButton(box, replay) {
  const button = document.createElement("button");
  button.type = "button";
  button.className = "player-start";
  button.textContent = `▶ ${t("replay.player.play", "Play")}`;
  button.setAttribute("aria-label", format("replay.player.play_named", { summary: replay.summary },
    "Play the replay: {summary}"));
  button.addEventListener("click", () => {
    play(box);
    box.querySelector("iframe")?.focus();
  });
  return button;
}

function play(box) {
  const replay = boxes.get(box);
  const frame = document.createElement("iframe");
  frame.className = "player";
  frame.title = format("replay.player.frame", { summary: replay.summary }, "3D replay: {summary}");
  frame.src = replay.viewer_url;
  box.replaceChildren(frame);
  box.dataset.state = "playing";
}

/** Pauses the player in `box` (viser's own pause, through the frame's dilemmaViewer). */
function pause(box) {
  const frame = box.querySelector("iframe");
  try {
    frame?.contentWindow?.dilemmaViewer?.pause();
  } catch {
    // Not loaded yet, or not our viewer: nothing is playing that could be paused.
  }
  if (frame) box.dataset.state = "paused";
}

/** Back to the "Play" button: the frame and everything it runs are gone. */
function stop(box) {
  const replay = boxes.get(box);
  if (!replay || box.dataset.state === "stopped") return;
  box.replaceChildren(playButton(box, replay));
  box.dataset.state = "stopped";
}

/**
 * A player for one replay (`viewer_url`, `summary` from the replay APIs). `start`: load and
 * play at once; by default only when created inside a click (a "Watch" button the respondent
 * pressed), else it waits behind its own "Play" button.
 */
export function createPlayer(replay, { start = globalThis.event?.type === "click" } = {}) {
  const box = document.createElement("div");
  box.className = "player-box";
  boxes.set(box, replay);
  if (start) play(box);
  else stop(box);
  watcher?.observe(box);
  return box;
}

/** Stops every player under `root` (a section being hidden, "Next"): a hidden player must not
 * keep running. Each goes back to its "Play" button. */
export function stopPlayers(root) {
  for (const box of root.querySelectorAll(".player-box")) stop(box);
  for (const frame of root.querySelectorAll("iframe.player")) {
    if (!frame.closest(".player-box")) frame.remove();
  }
}

/** Pauses every playing player under `root`, keeping where each is. */
export function pausePlayers(root) {
  for (const box of root.querySelectorAll(".player-box")) pause(box);
}
