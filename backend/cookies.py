"""The respondent's anonymous id in a signed cookie (HMAC-SHA256 with the secret key).

Tampering with the id breaks the signature, so a respondent can only ever reach their own row.
"""

from __future__ import annotations

import hashlib
import hmac

RESPONDENT_COOKIE = "dl_respondent"


def mac(key: str, payload: str) -> str:
    """HMAC-SHA256 in hex: the one signature behind every cookie and stored address hash."""
    return hmac.new(key.encode(), payload.encode(), hashlib.sha256).hexdigest()


def sign(respondent_id: str, secret: str) -> str:
    return f"{respondent_id}.{mac(secret, respondent_id)}"


def verify(value: str | None, secret: str) -> str | None:
    """The respondent id if the cookie is authentic, else None."""
    if not value or "." not in value:
        return None
    respondent_id, _, signature = value.partition(".")
    expected = mac(secret, respondent_id)
    # bytes: compare_digest refuses non-ASCII str, and a cookie may hold anything
    return respondent_id if hmac.compare_digest(signature.encode(), expected.encode()) else None
