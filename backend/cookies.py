"""The respondent's anonymous id in a signed cookie (HMAC-SHA256 with the secret key).

Tampering with the id breaks the signature, so a respondent can only ever reach their own row.
"""

from __future__ import annotations

import hashlib
import hmac

RESPONDENT_COOKIE = "dl_respondent"


def sign(respondent_id: str, secret: str) -> str:
    mac = hmac.new(secret.encode(), respondent_id.encode(), hashlib.sha256).hexdigest()
    return f"{respondent_id}.{mac}"


def verify(value: str | None, secret: str) -> str | None:
    """The respondent id if the cookie is authentic, else None."""
    if not value or "." not in value:
        return None
    respondent_id, _, mac = value.partition(".")
    expected = hmac.new(secret.encode(), respondent_id.encode(), hashlib.sha256).hexdigest()
    # bytes: compare_digest refuses non-ASCII str, and a cookie may hold anything
    return respondent_id if hmac.compare_digest(mac.encode(), expected.encode()) else None
