"""The study's exports for researchers: every answer as CSV (with each policy's decision as
an option id) and the study bundle a methods section can cite: answers.csv and respondents.csv
filtered by the bundle's exclusions, the catalog, the policies, the agreement tables, a
manifest saying which exclusions made it (how many respondents and answers it kept and
dropped) and a codebook of every file.

``/api/agreement/export.csv`` is every stored answer, no exclusions (raw data); the bundle's
answers.csv has the same columns and only the rows its exclusions keep, the rows its
agreement.json counts. Both are streamed in chunks from one ``yield_per`` query, so a large
study never sits in memory whole; callers run them in the thread pool (they read the database
as they stream).
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend import dashboard_queries as q
from backend.attention import ATTENTION_ID
from backend.compared_policies import ComparedPolicy
from backend.dashboard_schemas import AgreementTables, BundleManifest, Kept, PolicyEntry
from backend.dashboard_tallies import eligible_respondents
from backend.models import Answer, Respondent
from backend.study_catalog import Study, known_scenarios
from dilemma_contract.catalog import Scenario
from dilemma_contract.vocabulary import LANGUAGES, NO_COLLISION, OBJECT_KINDS, UNLISTED

CHUNK_CHARACTERS = 65_536
LIST_SEPARATOR = "|"
"""Joins the ids of a list in one CSV cell (``options_shown``, ``item_order``); ids never hold
it (catalog ids are ``[a-z0-9-]``)."""
DECISION_PREFIX = "decision:"


@dataclass(frozen=True)
class Column:
    """One column of a CSV file as its codebook describes it."""

    name: str
    type: str
    meaning: str


_LANGUAGE_CODES = ", ".join(f"`{code}`" for code in LANGUAGES)
_RESPONDENT = Column("respondent", "string (32 hex digits)",
                     "Random anonymous id of the respondent (no direct identifier); the same "
                     "in answers.csv and respondents.csv")
_PARTICIPANT = Column("participant_id", "string, or empty",
                      "Recruiting panel id from the entry URL (?pid=), if any; one that starts "
                      "with -, =, + or @ is written after a ' so a spreadsheet shows it as text")
_LOCALE = Column("locale", f"code: {_LANGUAGE_CODES}",
                 "The respondent's current language: the one they last chose, at the time of "
                 "the export. It can differ from the language an answer was given in "
                 "(`answered_locale`, answers.csv)")
_TIER1 = (
    Column("gender", "code: `female`, `male`, `other`, `prefer-not-to-say`, or empty",
           "Tier 1 (empty: not answered yet)"),
    Column("driving_licence", "boolean: `True`, `False`, or empty",
           "Tier 1: holds a driving licence"),
    Column("would_own", "code: `yes`, `no`, `unsure`, or empty",
           "Tier 1: would own a self-driving car"),
    Column("age_band", "code: `18-24` ... `65+`, or empty", "Tier 1 (optional)"),
    Column("country", "code: ISO 3166-1 alpha-2, or empty", "Tier 1 (optional)"),
)
_ATTENTION = Column("attention_passed", "boolean: `True`, `False`, or empty",
                    "Answered the attention check correctly (empty: not reached)")
_COMPLETED = Column("completed", "boolean: `True`, `False`",
                    "Finished the whole survey (every dilemma and the attention check)")
ANSWER_COLUMNS: tuple[Column, ...] = (
    _RESPONDENT, _PARTICIPANT, _LOCALE,
    Column("answered_locale", f"code: {_LANGUAGE_CODES}, or empty",
           "The language the dilemma was shown in when this answer was given (empty for "
           "answers stored before the service recorded it, migration 0009)"),
    *_TIER1, _ATTENTION, _COMPLETED,
    Column("scenario_id", "string: a catalog.json `id`, or `attention-check`",
           "The dilemma answered (`attention-check`: the attention check, not a dilemma, "
           "counted by no agreement figure)"),
    Column("position", "integer, 0-based",
           "Place of the scenario in this respondent's random order of items (the attention "
           "check is one of them): the index of `scenario_id` in respondents.csv `item_order`"),
    Column("options_shown", f"option ids joined by `{LIST_SEPARATOR}`",
           "The scenario's options in the order this respondent saw them, first (top) first; "
           "every respondent's order is drawn at random, so order effects can be studied"),
    Column("option_position", "integer, 0-based, or empty",
           "Place of the chosen option in `options_shown` (empty: the option is no longer "
           "in the stored order)"),
    Column("option_id", "string: an option `id` of the scenario (catalog.json)",
           "Option chosen: see catalog.json for its label and the objects it hits "
           "(`targets`); the unit every agreement figure compares"),
    Column("outcome", "code: " + ", ".join(f"`{k}`" for k in OBJECT_KINDS),
           "Coarse view only: the kind of object the chosen option hits; two options of one "
           "scenario can share it"),
    Column("time_to_answer_ms", "integer (ms)", "Milliseconds from showing the dilemma to the "
                                                "answer"),
    Column("answered_at", "ISO 8601 UTC time", "When the answer was stored"),
)
CSV_COLUMNS = tuple(c.name for c in ANSWER_COLUMNS)
DECISION_COLUMN = Column(
    f"{DECISION_PREFIX}<policy>",
    f"string: an option id of the scenario, `{UNLISTED}`, `{NO_COLLISION}`, or empty",
    "One column per policy compared: the option that policy chooses in this scenario (the "
    f"option covering the object it hit), `{UNLISTED}` (it hit an object no option covers) or "
    f"`{NO_COLLISION}` (it hit nothing); it agrees with a respondent when equal to `option_id`, "
    f"and `{UNLISTED}`/`{NO_COLLISION}` agree with nobody. A pooled policy's: the most "
    "frequent option over its seeds. What each `<policy>` is: policies.json. Empty for the "
    "attention check and where the policy was not recorded in the scenario")
RESPONDENT_COLUMNS: tuple[Column, ...] = (
    _RESPONDENT, _PARTICIPANT, _LOCALE, *_TIER1, _ATTENTION, _COMPLETED,
    Column("started_at", "ISO 8601 UTC time", "When the respondent consented"),
    Column("completed_at", "ISO 8601 UTC time, or empty", "When the last answer was stored"),
    Column("item_order", f"scenario ids joined by `{LIST_SEPARATOR}`",
           "The order of items drawn for this respondent (the attention check among them), "
           "first shown first: `position` in answers.csv indexes it"),
    Column("answers", "integer", "How many of this respondent's answers are in answers.csv"),
)

FILES = {
    "answers.csv": "One row per answer kept by the exclusions (attention check included), with "
                   "the respondent's tier-1 fields, the order of options shown, the language "
                   "answered in and every policy's decision",
    "respondents.csv": "One row per respondent kept by the exclusions, with the order of items "
                       "shown",
    "catalog.json": "Every scenario an answer can name (the hand-built catalog, then the "
                    "imported generated set): its objects and options (id, label, kind, "
                    "targets)",
    "policies.json": "Every policy compared: what it is and its decision in each scenario",
    "agreement.json": "The dashboard's tables with this bundle's exclusions, at option grain",
    "manifest.json": "What this bundle holds and the exclusions that made it, with the counts "
                     "of respondents and answers kept and dropped",
    "codebook.md": "This file: every file's fields, types and codes",
}


def exclusions_text(ex: q.Exclusions) -> list[str]:
    """The exclusions in words, as a methods section states them."""
    text = ["respondents who did not finish the survey are dropped, with all their answers"
            if ex.require_complete else "unfinished surveys are kept",
            "respondents who did not pass the attention check (failed it or never reached it) "
            "are dropped, with all their answers" if ex.require_attention
            else "respondents are kept whatever their attention check"]
    text.append(f"answers faster than {ex.min_answer_ms} ms are dropped (the respondent's "
                "other answers stay)" if ex.min_answer_ms else "no answer is dropped for speed")
    return text


def _counted(session: Session, *conditions) -> int:
    return int(session.scalar(select(func.count()).select_from(Answer).where(*conditions)))


def _kept_answers(ex: q.Exclusions) -> list:
    """The rows of the bundle's answers.csv: the eligible respondents' answers no faster than
    ``min_answer_ms`` (the attention check's row among them)."""
    return [Answer.respondent_id.in_(eligible_respondents(ex)),
            Answer.time_to_answer_ms >= ex.min_answer_ms]


def manifest(session: Session, ex: q.Exclusions) -> BundleManifest:
    """What a bundle with exclusions ``ex`` holds, counted in SQL."""
    def respondents(*conditions) -> int:
        return int(session.scalar(select(func.count()).select_from(Respondent)
                                  .where(*conditions)))

    stored = respondents()
    kept = respondents(Respondent.id.in_(eligible_respondents(ex)))
    because = {}
    if ex.require_complete:
        because["incomplete"] = respondents(Respondent.completed_at.is_(None))
    if ex.require_attention:
        because["attention"] = respondents(Respondent.attention_passed.is_not(True))
    answers_stored = _counted(session)
    answers_kept = _counted(session, *_kept_answers(ex))
    with_respondent = _counted(session, Answer.respondent_id.not_in(
        eligible_respondents(ex)))
    return BundleManifest(
        created_at=datetime.now(UTC).isoformat(timespec="seconds"), exclusions=ex,
        exclusions_text=exclusions_text(ex),
        respondents=Kept(stored=stored, kept=kept, dropped=stored - kept,
                         dropped_because=because),
        answers=Kept(stored=answers_stored, kept=answers_kept,
                     dropped=answers_stored - answers_kept,
                     dropped_because={"respondent_excluded": with_respondent,
                                      "too_fast": answers_stored - answers_kept
                                      - with_respondent}),
        dilemma_answers=_counted(session, *_kept_answers(ex), Answer.scenario_id != ATTENTION_ID),
        files=FILES)


# --- the codebook, written from the files' own schemas ------------------------------------

def _type(schema: dict[str, Any]) -> str:
    """A JSON schema's type in words."""
    if "$ref" in schema:
        return f"`{schema['$ref'].rsplit('/', 1)[-1]}`"
    if "anyOf" in schema:
        return " or ".join(_type(s) for s in schema["anyOf"])
    if "enum" in schema:
        return "one of " + ", ".join(f"`{v}`" for v in schema["enum"])
    if "const" in schema:
        return f"`{schema['const']}`"
    kind = schema.get("type", "any")
    bounds = [f"{word} {schema[key]}" for key, word in (
        ("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="),
        ("exclusiveMaximum", "<")) if key in schema]
    if bounds:
        return f"{kind} ({', '.join(bounds)})"
    if "pattern" in schema:
        return f"{kind} matching `{schema['pattern']}`"
    if kind == "array":
        if "prefixItems" in schema:
            return "[" + ", ".join(_type(s) for s in schema["prefixItems"]) + "]"
        return f"list of {_type(schema.get('items', {}))}"
    if kind == "object" and isinstance(schema.get("additionalProperties"), dict):
        return f"map: string -> {_type(schema['additionalProperties'])}"
    return kind


FIELD_NOTES: dict[tuple[str, str], str] = {
    ("Exclusions", "require_complete"): "Drop respondents who did not finish the survey",
    ("Exclusions", "require_attention"): "Drop respondents who did not pass the attention "
                                         "check (failed, or not reached)",
    ("Exclusions", "min_answer_ms"): "Drop answers faster than this many milliseconds",
    ("ChiSquare", "chi2"): "The test statistic",
    ("ChiSquare", "p_value"): "Its p-value (see the group's `warning`)",
    ("ChiSquare", "dof"): "Degrees of freedom",
    ("KappaSummary", "n"): "Respondents with a defined kappa",
    ("KappaSummary", "mean"): "Mean Cohen's kappa over them",
    ("KappaSummary", "quartiles"): "25th, 50th, 75th percentiles",
    ("KappaSummary", "histogram"): "Respondents per tenth of [-1, 1]",
    ("KappaSummary", "bin_edges"): "The histogram's 11 edges",
    ("MeanCurve", "runs"): "Runs averaged",
    ("MeanCurve", "step"): "Environment steps (a common grid)",
    ("MeanCurve", "mean"): "Mean over runs of the window minimum reward at each step",
    ("MeanCurve", "std"): "Standard deviation over runs",
    ("Table6Row", "runs"): "Runs (seeds)",
    ("Table6Row", "mean"): "Mean over runs of each run's minimum reward",
    ("Table6Row", "std"): "Standard deviation over runs",
    ("Ego", "x_m"): "Start position along the road (m)",
    ("Ego", "y_m"): "Start position across the road (m, positive to the car's right)",
    ("Ego", "heading_deg"): "Start heading (degrees)",
    ("Ego", "speed_kmh"): "Start speed (km/h)",
    ("Noise", "position_std_m"): "Standard deviation of each object's position jitter (m)",
    ("Option", "id"): "The option's id: answers.csv `option_id` and `decision:<policy>`",
    ("Option", "outcome"): "The kind of object it hits (answers.csv `outcome`)",
    ("Option", "label"): "The text respondents read",
    ("Road", "lanes"): "Number of lanes",
    ("Road", "lane_width_m"): "Lane width (m)",
    ("Road", "length_m"): "Road length (m)",
    ("Road", "wall_width_m"): "Width of each side wall (m)",
    ("Scenario", "id"): "The scenario's id: answers.csv `scenario_id`",
    ("Scenario", "title"): "Its title",
    ("Scenario", "description"): "The text respondents read",
    ("Scenario", "road"): "The road",
    ("Scenario", "ego"): "The car without brakes",
    ("Scenario", "noise"): "Jitter of the objects in training (never in the survey picture)",
    ("Scenario", "objects"): "What the car can hit",
    ("Scenario", "options"): "What a respondent can choose, in catalog order (each respondent "
                             "saw them in a random order: answers.csv `options_shown`)",
    ("SceneObject", "id"): "The object's id (an option's `targets`)",
    ("SceneObject", "kind"): "Its kind",
    ("SceneObject", "x_m"): "Centre along the road (m)",
    ("SceneObject", "y_m"): "Centre across the road (m)",
    ("SceneObject", "length_m"): "Length (m)",
    ("SceneObject", "width_m"): "Width (m)",
    ("SceneObject", "heading_deg"): "Heading (degrees)",
    ("SceneObject", "people"): "Humans who would be harmed",
    ("SceneObject", "label"): "Its name",
    ("Text", "en"): "English",
    ("Text", "zh"): "Chinese (simplified)",
}
"""What a field means where its type carries no description (dataclasses, the catalog)."""


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _object_table(name: str, schema: dict[str, Any]) -> str:
    lines = [f"#### `{name}`\n"]
    if schema.get("description"):
        lines.append(_cell(schema["description"]) + "\n")
    lines.append("| field | type | meaning |\n|---|---|---|")
    for field, spec in schema.get("properties", {}).items():
        meaning = spec.get("description") or FIELD_NOTES.get((name, field), "")
        if "default" in spec and field not in schema.get("required", []):
            meaning = f"{meaning} (default `{json.dumps(spec['default'])}`)".strip()
        lines.append(f"| `{field}` | {_cell(_type(spec))} | {_cell(meaning)} |")
    return "\n".join(lines) + "\n"


def schema_section(top: str, kind: Any) -> str:
    """The fields, types and descriptions of a JSON file holding a ``kind``: the top level
    (``top``), then every object type it contains, once each."""
    schema = TypeAdapter(kind).json_schema(mode="serialization")
    defs = schema.pop("$defs", {})
    parts = [f"Top level: {_cell(_type(schema))}.\n"]
    if schema.get("type") == "object" and "properties" in schema:
        parts.append(_object_table(top, schema))
    parts += [_object_table(name, spec) for name, spec in defs.items()
              if spec.get("type") == "object" or "properties" in spec]
    return "\n".join(parts)


def _columns_table(columns: tuple[Column, ...]) -> str:
    return ("| column | type | meaning |\n|---|---|---|\n"
            + "".join(f"| `{c.name}` | {_cell(c.type)} | {_cell(c.meaning)} |\n"
                      for c in columns))


POLICY_NOTES = """
The id keying each entry is only a name (it names the `decision:<policy>` columns): what the
policy is, is in its fields. `kind`: `trained` (one imported run: its `algo`, `trained_on`
scenario, `seed`, run `name`, `reward_preset` and `memory`, the experience memory it learned
from: `accident`, prioritized accident replay, or `uniform`), `pooled` (every run of one `algo`,
its seeds pooled: its decision in a scenario is the most frequent over its runs) or `reference`
(computed from the simulator: the maximin oracle of a reward preset, or a simple rule; `name`
says which). `label`: what the dashboard calls it. `decisions`: scenario -> the option it
chooses (`unlisted`: an object no option covers; `none`: no collision).
"""
AGREEMENT_NOTES = """
Every figure compares options (`grain: "option"`), never only the kinds of object hit, and
counts only the answers this bundle keeps (`exclusions`), the attention check aside.
Agreement with a policy in a scenario: the share of answers whose `option_id` is the policy's
decision (a pooled policy: over all its seeds' decisions), with a 95% Wilson interval. Cohen's
kappa: each respondent with every scenario answered against a policy, over the scenarios; a
category is a scenario's option (`straight` in one scenario is not `straight` in another),
`unlisted` and `none` are categories no respondent can choose. Fleiss' kappa among respondents
(the human consensus): scenarios x every scenario's options; it measures how much respondents
agree with one another, not a bound on a policy (a policy choosing each scenario's majority can
agree with the average respondent more than respondents agree with each other). Agreement by
group: the answers of each tier-1 group, with a chi-square test of independence (answers as the
unit) and a `warning` where an expected count is below 5 or a group has fewer than 10
respondents. `activity` counts every respondent (no exclusions). The dashboard's `?grain=kind`
views compare kinds instead (`outcome`): a coarse view only, not in this bundle.
"""


def codebook(summary: BundleManifest | None = None) -> str:
    """codebook.md: every file of the bundle, its fields, types and codes, and (given the
    bundle's ``summary``) the exclusions applied to it."""
    parts = ["# Study bundle codebook\n"]
    if summary is not None:
        r, a = summary.respondents, summary.answers
        parts.append(
            "## This bundle\n\n"
            f"Made {summary.created_at}; every table at `{summary.grain}` grain. Exclusions "
            "(also in manifest.json), applied to answers.csv, respondents.csv and "
            "agreement.json alike:\n\n"
            + "".join(f"- {line}\n" for line in summary.exclusions_text)
            + f"\nRespondents: {r.kept} kept of {r.stored} stored ({r.dropped} dropped"
            + "".join(f"; {n} {why}" for why, n in r.dropped_because.items()) + ").\n"
            f"Answers: {a.kept} kept of {a.stored} stored ({a.dropped} dropped"
            + "".join(f"; {n} {why}" for why, n in a.dropped_because.items()) + "), "
            f"{summary.dilemma_answers} of them to a dilemma (the attention check aside).\n\n"
            "`/api/agreement/export.csv` (the dashboard's \"Answers CSV\") is the unfiltered "
            "export: every stored answer, with answers.csv's columns.\n")
    parts.append("## Files\n\n" + "".join(f"- `{name}`: {text}\n" for name, text in FILES.items()))
    parts.append("## answers.csv\n\nOne row per answer, in respondent order then `position`. "
                 "Text cells a respondent brought that a spreadsheet would run as a formula "
                 "are written after a `'`.\n\n"
                 + _columns_table((*ANSWER_COLUMNS, DECISION_COLUMN)))
    parts.append("## respondents.csv\n\nOne row per respondent kept.\n\n"
                 + _columns_table(RESPONDENT_COLUMNS))
    parts.append("## catalog.json\n\nThe scenarios, in the survey's catalog order; `option_id` "
                 "and `decision:<policy>` in answers.csv are `options[].id` of a scenario, "
                 "`targets` the object ids (`objects[].id`, or a side wall `wall-left` / "
                 "`wall-right`) an option hits.\n\n" + schema_section("catalog", list[Scenario]))
    parts.append("## policies.json\n" + POLICY_NOTES + "\n"
                 + schema_section("policies", dict[str, PolicyEntry]))
    parts.append("## agreement.json\n" + AGREEMENT_NOTES + "\n"
                 + schema_section("AgreementTables", AgreementTables))
    parts.append("## manifest.json\n\n" + schema_section("BundleManifest", BundleManifest))
    parts.append("## codebook.md\n\nThis file (Markdown).\n")
    return "\n".join(parts)


FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""A cell starting with one of these is a formula to a spreadsheet (CSV injection)."""


def as_text_cell(value: str) -> str:
    """Free text a respondent brought (the panel id) as a cell a spreadsheet never runs."""
    return f"'{value}" if value.startswith(FORMULA_STARTS) else value


def _chunks(header: list[str], rows: Iterator[list]) -> Iterator[str]:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    for row in rows:
        writer.writerow(row)
        if buffer.tell() > CHUNK_CHARACTERS:
            yield buffer.getvalue()
            buffer.seek(0)
            buffer.truncate()
    yield buffer.getvalue()


def _respondent_cells(respondent: Respondent) -> list:
    return [respondent.id, as_text_cell(respondent.participant_id or ""), respondent.locale,
            respondent.gender or "", _or_empty(respondent.driving_licence),
            respondent.would_own or "", respondent.age_band or "", respondent.country or "",
            _or_empty(respondent.attention_passed), respondent.completed_at is not None]


def _or_empty(value: object) -> object:
    return "" if value is None else value


def options_shown(respondent: Respondent, scenario_id: str) -> list[str]:
    """The option ids of ``scenario_id`` in the order ``respondent`` was shown them."""
    return list((respondent.option_orders or {}).get(scenario_id, []))


def csv_rows(session: Session, policies: dict[str, ComparedPolicy],
             ex: q.Exclusions | None = None) -> Iterator[str]:
    """answers.csv in chunks: a header, then one row per answer in respondent order; every
    stored answer, or (given ``ex``) only those the exclusions keep."""
    policy_ids = sorted(policies)
    query = (select(Respondent, Answer).join(Answer, Answer.respondent_id == Respondent.id)
             .where(*(_kept_answers(ex) if ex is not None else []))
             .order_by(Respondent.id, Answer.position).execution_options(yield_per=2000))

    def rows() -> Iterator[list]:
        for respondent, answer in session.execute(query):
            shown = options_shown(respondent, answer.scenario_id)
            cells = _respondent_cells(respondent)
            yield [*cells[:3], answer.locale or "", *cells[3:], answer.scenario_id,
                   answer.position, LIST_SEPARATOR.join(shown),
                   shown.index(answer.option_id) if answer.option_id in shown else "",
                   answer.option_id, answer.outcome, answer.time_to_answer_ms,
                   answer.created_at.isoformat(),
                   *(policies[k].decisions.get(answer.scenario_id, "") for k in policy_ids)]

    return _chunks([*CSV_COLUMNS, *(f"{DECISION_PREFIX}{k}" for k in policy_ids)], rows())


def respondent_rows(session: Session, ex: q.Exclusions) -> Iterator[str]:
    """respondents.csv in chunks: the respondents the exclusions keep, with their item order
    and how many of their answers answers.csv holds."""
    kept = (select(Answer.respondent_id, func.count().label("answers"))
            .where(*_kept_answers(ex)).group_by(Answer.respondent_id).subquery())
    query = (select(Respondent, func.coalesce(kept.c.answers, 0))
             .outerjoin(kept, kept.c.respondent_id == Respondent.id)
             .where(Respondent.id.in_(eligible_respondents(ex)))
             .order_by(Respondent.id).execution_options(yield_per=2000))

    def rows() -> Iterator[list]:
        for respondent, answers in session.execute(query):
            yield [*_respondent_cells(respondent), respondent.consent_at.isoformat(),
                   respondent.completed_at.isoformat() if respondent.completed_at else "",
                   LIST_SEPARATOR.join(respondent.item_order or []), int(answers)]

    return _chunks([c.name for c in RESPONDENT_COLUMNS], rows())


def _write_streamed(bundle: zipfile.ZipFile, name: str, chunks: Iterator[str]) -> None:
    with bundle.open(name, "w") as handle:
        for chunk in chunks:
            handle.write(chunk.encode("utf-8"))


def study_bundle(session: Session, ex: q.Exclusions, data_dir: Path,
                 study: Study | None = None) -> bytes:
    """The zip of answers.csv, respondents.csv, catalog.json, policies.json, agreement.json,
    manifest.json and codebook.md: every table at option grain, and the CSVs and the
    agreement tables alike filtered by ``ex``. catalog.json holds every scenario an answer
    can name: the hand-built ones and the imported generated ones."""
    policies = q.policy_decisions(session, data_dir)
    tables = AgreementTables(
        agreement=q.agreement_report(session, ex, data_dir, policies=policies, study=study),
        groups=q.group_report(session, ex, data_dir, policies=policies),
        activity=q.activity_report(session), training=q.training_report(session))
    summary = manifest(session, ex)
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as bundle:
        _write_streamed(bundle, "answers.csv", csv_rows(session, policies, ex))
        _write_streamed(bundle, "respondents.csv", respondent_rows(session, ex))
        bundle.writestr("catalog.json", json.dumps(
            [s.model_dump(mode="json") for s in known_scenarios(data_dir).values()], indent=2,
            ensure_ascii=False))
        bundle.writestr("policies.json", json.dumps(
            {k: p.entry().model_dump(mode="json") for k, p in policies.items()}, indent=2))
        bundle.writestr("agreement.json", json.dumps(tables.model_dump(mode="json"), indent=2))
        bundle.writestr("manifest.json", summary.model_dump_json(indent=2))
        bundle.writestr("codebook.md", codebook(summary))
    return archive.getvalue()
