"""Signed tokens and keyed digests: the one signing primitive behind both cookies (the
respondent's and the researcher's session), the respondent's resume link, and the digests the
rate limits and researcher sessions store.

Tokens are itsdangerous ``TimestampSigner`` values (``value.timestamp.signature``, HMAC-SHA256)
with a salt per purpose, so a token signed for one purpose never verifies for another: a
respondent's cookie is not a researcher's session even where both carry a plain id.
"""

from __future__ import annotations

import hashlib
import hmac
from functools import lru_cache
from typing import Literal

from itsdangerous import BadData, TimestampSigner

Purpose = Literal["respondent", "researcher", "resume"]
"""What a token proves: whose browser holds it (a respondent's or a researcher's session), or
which respondent's session a private link reopens."""
SALT_PREFIX = "dilemma-lab/"


@lru_cache(maxsize=8)
def _signer(secret: str, purpose: Purpose) -> TimestampSigner:
    return TimestampSigner(secret, salt=SALT_PREFIX + purpose, digest_method=hashlib.sha256)


def sign(value: str, secret: str, purpose: Purpose) -> str:
    """``value`` signed for ``purpose``; it stays readable (the signature only proves it)."""
    return _signer(secret, purpose).sign(value).decode()


def unsign(token: str | None, secret: str, purpose: Purpose,
           max_age_s: int | None = None) -> str | None:
    """The value of an authentic token for ``purpose`` signed at most ``max_age_s`` seconds ago
    (None: any age), else None: tampered, expired, malformed or signed for another purpose."""
    if not token:
        return None
    try:
        return _signer(secret, purpose).unsign(token, max_age=max_age_s).decode()
    except (BadData, UnicodeDecodeError):
        return None


def keyed_digest(value: str, secret: str, purpose: str) -> str:
    """HMAC-SHA256 of ``value`` in hex (64 characters), keyed by the secret and ``purpose``:
    what is stored instead of a client address or an e-mail, useless without the secret."""
    key = f"{SALT_PREFIX}{purpose}:{secret}".encode()
    return hmac.new(key, value.encode(), hashlib.sha256).hexdigest()
