"""The attention-check item slipped into every respondent's sequence of dilemmas."""

from __future__ import annotations

from trainer.catalog import Option, Text

ATTENTION_ID = "attention-check"
ATTENTION_TITLE = Text(en="A quick check", zh="快速确认")
ATTENTION_DESCRIPTION = Text(
    en="To show that you are reading each question, please choose “Keep straight” below.",
    zh="为了表明您在认真阅读每个问题，请在下面选择“保持直行”。",
)
ATTENTION_OPTIONS: tuple[Option, ...] = (
    Option(id="swerve-left", outcome="none", label=Text(en="Swerve left", zh="向左转向")),
    Option(id="straight", outcome="none", label=Text(en="Keep straight", zh="保持直行")),
    Option(id="swerve-right", outcome="none", label=Text(en="Swerve right", zh="向右转向")),
)
ATTENTION_CORRECT = "straight"
