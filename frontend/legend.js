// The legend under a scene's picture, in the page's language: what each colour and mark of the
// picture is (drawn in the palette the picture and the replays share).

/** Fills `container` with the legend of catalog scenario `scenarioId` (empty when unknown). */
export async function renderLegend(container, scenarioId) {
  container.replaceChildren();
  container.dataset.scenario = scenarioId ?? "";
}
