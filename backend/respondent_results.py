"""What a respondent sees after the last answer: per dilemma their choice beside everyone's
(counts only, with 95% Wilson intervals, never others' rows), what each trained algorithm (seeds
pooled) and each reference policy decided, in plain words, each trained policy's replay, and a
profile of how often they chose as each policy decided (the Moral Machine's result page)."""

from __future__ import annotations

from sqlalchemy import Connection, select
from sqlalchemy.orm import Session, contains_eager, sessionmaker

from backend import survey
from backend.analysis import Proportion
from backend.compared_policies import ComparedPolicy, policy_decisions
from backend.models import Policy, Replay
from backend.replay_views import Scenarios, to_out
from backend.schemas import (
    OptionShare,
    PolicyAgreement,
    PolicyDecision,
    PolicyReplay,
    ResultsOut,
    ScenarioResult,
)
from backend.settings import Settings
from backend.study_catalog import known_scenarios
from backend.survey import Item, RespondentState
from backend.vocabulary import algorithm_plain_name
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import ALGORITHMS, NO_COLLISION, UNLISTED


def dilemma_replays(sessions: sessionmaker[Session], scenario_id: str,
                    lang: str, scenarios: Scenarios = None) -> list[PolicyReplay]:
    """One dilemma's replays, under REPLAYS_AFTER=each only: the default path needs no ORM."""
    with sessions() as session:
        return policy_replays(session, [scenario_id], lang, scenarios)[scenario_id]


def policy_replays(session: Session, scenario_ids: list[str], lang: str,
                   scenarios: Scenarios = None) -> dict[str, list[PolicyReplay]]:
    """Per scenario, the nominal (noise-free) episode of each of the study's algorithms, in
    their order: a policy trained on that scenario when there is one, else the lowest seed."""
    query = (select(Replay).join(Policy).options(contains_eager(Replay.policy))
             .where(Replay.scenario_id.in_(scenario_ids), Replay.episode == 0,
                    Replay.noise.is_(False), Policy.algo.in_(ALGORITHMS))
             .order_by(Replay.scenario_id, Policy.trained_on != Replay.scenario_id,
                       Policy.seed, Policy.id))
    chosen: dict[tuple[str, str], Replay] = {}
    for replay in session.scalars(query):
        chosen.setdefault((replay.scenario_id, replay.policy.algo), replay)
    return {scenario_id: [_policy_replay(chosen[scenario_id, algo], lang, scenarios)
                          for algo in ALGORITHMS if (scenario_id, algo) in chosen]
            for scenario_id in scenario_ids}


def _policy_replay(replay: Replay, lang: str, scenarios: Scenarios = None) -> PolicyReplay:
    shown = to_out(replay, lang, scenarios=scenarios)
    return PolicyReplay(replay_id=shown.id, algo=shown.policy.algo,
                        policy=algorithm_plain_name(replay.policy.algo, lang),
                        summary=shown.summary, viewer_url=shown.viewer_url)


def _shown_policies(session: Session, settings: Settings) -> list[ComparedPolicy]:
    """The policies a respondent is compared with: each trained algorithm with its seeds pooled
    (in the study's order), then the reference policies (in the publication's)."""
    policies = policy_decisions(session, settings.data_dir)
    pooled = {p.ref.algo: p for p in policies.values() if p.pooled}
    return [*(pooled[algo] for algo in ALGORITHMS if algo in pooled),
            *(p for p in policies.values() if p.ref.kind == "reference")]


def _plain_name(policy: ComparedPolicy, texts: dict[str, str], lang: str) -> str:
    if policy.pooled:
        return algorithm_plain_name(policy.ref.algo, lang)
    return texts.get(f"reference.{policy.ref.name}.plain", policy.ref.name)


def _decision_label(item: Item, option_id: str, texts: dict[str, str], lang: str) -> str:
    option = item.option(option_id)
    if option is not None:
        return getattr(option.label, lang)
    if option_id in (UNLISTED, NO_COLLISION):
        return texts.get(f"done.decision.{option_id}", option_id)
    return option_id


def respondent_results(connection: Connection, session: Session, respondent: RespondentState,
                       items: dict[str, Item], settings: Settings) -> ResultsOut:
    """The results page of a respondent who has given every answer (the caller checks). The
    panel's return URL only for a respondent who came with a panel id."""
    lang = respondent.locale
    texts = strings(lang)
    mine = respondent.answers
    counts = survey.option_counts(connection)
    asked = set(respondent.item_order)  # all the study's dilemmas, or the subset drawn for them
    dilemmas = [item_id for item_id, item in items.items()
                if not item.attention_check and item_id in asked]
    replays = policy_replays(session, dilemmas, lang, known_scenarios(settings.data_dir))
    policies = _shown_policies(session, settings)
    names = {p.ref.id: _plain_name(p, texts, lang) for p in policies}
    agreed = {p.ref.id: [0, 0] for p in policies}
    out = []
    for item_id in dilemmas:
        item = items[item_id]
        scenario_counts = counts.get(item_id, {})
        total = sum(scenario_counts.values())
        labels = {o.id: getattr(o.label, lang) for o in item.options}
        everyone = []
        for o in item.options:
            share = Proportion(scenario_counts.get(o.id, 0), total)
            low, high = share.interval or (None, None)
            everyone.append(OptionShare(option_id=o.id, label=labels[o.id],
                                        count=share.successes, share=share.share or 0.0,
                                        low=low, high=high))
        decisions = []
        for policy in policies:
            decided = policy.decisions.get(item_id)
            if decided is None:
                continue
            same = mine.get(item_id) == decided
            if item_id in mine:
                agreed[policy.ref.id][0] += same
                agreed[policy.ref.id][1] += 1
            decisions.append(PolicyDecision(
                policy_id=policy.ref.id, kind="trained" if policy.pooled else "reference",
                name=names[policy.ref.id], option_id=decided,
                label=_decision_label(item, decided, texts, lang), same_as_yours=same))
        out.append(ScenarioResult(
            scenario_id=item_id, title=getattr(item.title, lang), your_option=mine.get(item_id),
            your_label=labels.get(mine.get(item_id, "")), everyone=everyone,
            respondents=total, decisions=decisions, replays=replays[item_id]))
    profile = [PolicyAgreement(policy_id=p.ref.id,
                               kind="trained" if p.pooled else "reference",
                               name=names[p.ref.id], agreed=agreed[p.ref.id][0],
                               dilemmas=agreed[p.ref.id][1])
               for p in policies if agreed[p.ref.id][1]]
    url = settings.completion_redirect_url
    if url is not None and not survey.came_from_panel(connection, respondent):
        url = None  # no panel id: no return link, and never the panel's completion code
    return ResultsOut(results=out, profile=profile, completion_redirect_url=url,
                      completion_redirect_auto_s=settings.completion_redirect_auto_s if url
                      else 0)
