"""The attention-check item slipped into every respondent's sequence of dilemmas."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from dilemma_contract.catalog import Text
from dilemma_contract.vocabulary import NO_COLLISION


class AttentionOption(BaseModel):
    """An answer of the attention check: shaped like a dilemma's option (id, outcome, label) for
    the survey, but it hits nothing, so it has no targets and its outcome is ``none``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str
    label: Text
    outcome: str = NO_COLLISION


ATTENTION_ID = "attention-check"
ATTENTION_TITLE = Text(en="A quick check", zh="快速确认")
ATTENTION_DESCRIPTION = Text(
    en="To show that you are reading each question, please choose “Keep straight” below.",
    zh="为了表明您在认真阅读每个问题，请在下面选择“保持直行”。",
)
ATTENTION_OPTIONS: tuple[AttentionOption, ...] = (
    AttentionOption(id="swerve-left", label=Text(en="Swerve left", zh="向左转向")),
    AttentionOption(id="straight", label=Text(en="Keep straight", zh="保持直行")),
    AttentionOption(id="swerve-right", label=Text(en="Swerve right", zh="向右转向")),
)
ATTENTION_CORRECT = "straight"
