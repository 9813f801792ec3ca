"""Dilemma Lab's web service (survey, replays, agreement). Reads what the trainer writes."""
