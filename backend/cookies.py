"""The respondent's anonymous id in a signed cookie; the same token is the private resume link.

Tampering with the id breaks the signature, so a respondent can only ever reach their own row.
The token never expires on the server: the cookie's own max-age (``COOKIE_MAX_AGE_DAYS``) is the
limit in a browser, and a resume link works as long as the respondent exists.
"""

from __future__ import annotations

from backend.tokens import sign, unsign

RESPONDENT_COOKIE = "dl_respondent"


def respondent_token(respondent_id: str, secret: str) -> str:
    return sign(respondent_id, secret, "respondent")


def respondent_from_token(token: str | None, secret: str) -> str | None:
    """The respondent id if the cookie (or resume token) is authentic, else None."""
    return unsign(token, secret, "respondent")
