// The embedded 3D replay player (viser's offline client in an iframe), shared by the survey's
// pages and the researchers' replay page.

/** A player for one replay (`viewer_url`, `summary` from the replay APIs). */
export function createPlayer(replay) {
  const frame = document.createElement("iframe");
  frame.className = "player";
  frame.title = replay.summary;
  frame.loading = "lazy";
  frame.src = replay.viewer_url;
  return frame;
}

/** Stops every player under `root` (a section being hidden, "Next"): a hidden player must not
 * keep running. */
export function stopPlayers(root) {
  for (const frame of root.querySelectorAll("iframe.player")) frame.remove();
}
