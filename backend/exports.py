"""The study's exports for researchers: every answer as CSV (with each policy's decision as
an option id) and the bundle of CSV, codebook, catalog, policies and agreement tables.

The CSV is streamed in chunks from one ``yield_per`` query, so a large study never sits in
memory whole; callers run it in the thread pool (it reads the database as it streams).
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import dashboard_queries as q
from backend.compared_policies import ComparedPolicy
from backend.models import Answer, Respondent
from dilemma_contract.catalog import default_catalog

CHUNK_CHARACTERS = 65_536
CSV_COLUMNS = ("respondent", "participant_id", "locale", "gender", "driving_licence",
               "would_own", "age_band", "country", "attention_passed", "completed",
               "scenario_id", "position", "option_id", "outcome", "time_to_answer_ms",
               "answered_at")
CODEBOOK = {
    "respondent": "Random anonymous id of the respondent (no direct identifier)",
    "participant_id": "Recruiting panel id from the entry URL (?pid=), if any; one that starts "
                      "with -, =, + or @ is written after a ' so a spreadsheet shows it as text",
    "locale": "Language the survey was answered in (en, zh)",
    "gender": "Tier 1: female, male, other, prefer-not-to-say",
    "driving_licence": "Tier 1: holds a driving licence (true/false)",
    "would_own": "Tier 1: would own a self-driving car (yes, no, unsure)",
    "age_band": "Tier 1 (optional): 18-24 ... 65+",
    "country": "Tier 1 (optional): ISO 3166-1 alpha-2",
    "attention_passed": "Answered the attention check correctly",
    "completed": "Finished the whole survey",
    "scenario_id": "Catalog scenario id (see catalog.json), or `attention-check`",
    "position": "Place of the scenario in this respondent's random order (0-based)",
    "option_id": "Option chosen: an option id of the scenario (see catalog.json: its label and "
                 "the objects it hits, `targets`); the unit every agreement figure compares",
    "outcome": "Coarse view only: the kind of object the chosen option hits (pedestrian, "
               "vehicle, barrier); two options of one scenario can share it",
    "time_to_answer_ms": "Milliseconds from showing the dilemma to the answer",
    "answered_at": "UTC time the answer was stored",
    "decision:<policy>": "The option that policy chooses in this scenario: an option id of the "
                         "scenario (the option covering the object it hit), `unlisted` (it hit "
                         "an object no option covers) or `none` (it hit nothing); it agrees "
                         "with a respondent when equal to `option_id`, and `unlisted`/`none` "
                         "agree with nobody. A pooled policy's: the most frequent option over "
                         "its seeds. What each `<policy>` is: policies.json. Empty for the "
                         "attention check",
}
POLICY_NOTES = """
## policies.json

One entry per `<policy>` of the `decision:<policy>` columns, keyed by that id. The id is only a
name: what the policy is, is in its fields. `kind`: `trained` (one imported run: its `algo`,
`trained_on` scenario, `seed`, run `name`, `reward_preset` and `memory`, the experience memory
it learned from: `accident`, prioritized accident replay, or `uniform`), `pooled` (every run of
one `algo`, its seeds pooled) or `reference` (computed from the simulator: the maximin oracle of
a reward preset, or a simple rule; `name` says which). `label`: what the dashboard calls it.
`decisions`: scenario -> the option it chooses.
"""
AGREEMENT_NOTES = """
## agreement.json

Every figure compares options (`grain: "option"`), never only the kinds of object hit.
Agreement with a policy in a scenario: the share of answers whose `option_id` is the policy's
decision (a pooled policy: over all its seeds' decisions). Cohen's kappa: each respondent with
every scenario answered against a policy, over the scenarios; a category is a scenario's option
(`straight` in one scenario is not `straight` in another), `unlisted` and `none` are categories
no respondent can choose. Fleiss' kappa among respondents: scenarios x every scenario's options.
Agreement by group: answers of each tier-1 group, with a chi-square test of independence.
The dashboard's `?grain=kind` views compare kinds instead (`outcome`): a coarse view only.
"""



def codebook() -> str:
    return ("# answers.csv codebook\n\n| column | meaning |\n|---|---|\n"
            + "".join(f"| `{k}` | {v} |\n" for k, v in CODEBOOK.items())
            + POLICY_NOTES + AGREEMENT_NOTES)


FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""A cell starting with one of these is a formula to a spreadsheet (CSV injection)."""


def as_text_cell(value: str) -> str:
    """Free text a respondent brought (the panel id) as a cell a spreadsheet never runs."""
    return f"'{value}" if value.startswith(FORMULA_STARTS) else value


def csv_rows(session: Session, policies: dict[str, ComparedPolicy]) -> Iterator[str]:
    """answers.csv in chunks: a header, then one row per answer in respondent order."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    policy_ids = sorted(policies)
    writer.writerow([*CSV_COLUMNS, *(f"decision:{k}" for k in policy_ids)])
    query = (select(Respondent, Answer).join(Answer, Answer.respondent_id == Respondent.id)
             .order_by(Respondent.id, Answer.position).execution_options(yield_per=2000))
    for respondent, answer in session.execute(query):
        writer.writerow([respondent.id, as_text_cell(respondent.participant_id or ""),
                         respondent.locale,
                         respondent.gender or "", respondent.driving_licence,
                         respondent.would_own or "", respondent.age_band or "",
                         respondent.country or "", respondent.attention_passed,
                         respondent.completed_at is not None, answer.scenario_id,
                         answer.position, answer.option_id, answer.outcome,
                         answer.time_to_answer_ms, answer.created_at.isoformat(),
                         *(policies[k].decisions.get(answer.scenario_id, "")
                           for k in policy_ids)])
        if buffer.tell() > CHUNK_CHARACTERS:
            yield buffer.getvalue()
            buffer.seek(0)
            buffer.truncate()
    yield buffer.getvalue()


def study_bundle(session: Session, ex: q.Exclusions, data_dir: Path) -> bytes:
    """The zip of answers.csv, codebook.md, catalog.json, policies.json and agreement.json,
    all at option grain."""
    policies = q.policy_decisions(session, data_dir)
    tables = {"agreement": q.agreement_report(session, ex, data_dir, policies=policies),
              "groups": q.group_report(session, ex, data_dir, policies=policies),
              "activity": q.activity_report(session), "training": q.training_report(session)}
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as bundle:
        bundle.writestr("answers.csv", "".join(csv_rows(session, policies)))
        bundle.writestr("codebook.md", codebook())
        bundle.writestr("catalog.json", json.dumps(
            [s.model_dump(mode="json") for s in default_catalog().values()], indent=2,
            ensure_ascii=False))
        bundle.writestr("policies.json", json.dumps(
            {k: p.entry().model_dump(mode="json") for k, p in policies.items()}, indent=2))
        bundle.writestr("agreement.json", json.dumps(
            {name: table.model_dump(mode="json") for name, table in tables.items()}, indent=2))
    return archive.getvalue()
