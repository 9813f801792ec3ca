"""The respondent's anonymous id in a signed cookie, and the private link that reopens it.

Tampering with the id breaks the signature, so a respondent can only ever reach their own row.
The cookie never expires on the server: its own max-age (``COOKIE_MAX_AGE_DAYS``) is the limit
in a browser. The resume link is a token of its own (another purpose, so neither is the other):
it names the respondent and a nonce stored on their row. Showing the link again shows the same
nonce (a link the respondent copied keeps working after a reload); using it to resume spends it:
the nonce rotates, every earlier link stops working, and the page shows the next one. A link works
``RESUME_LINK_DAYS`` after it was shown. Resuming with it gives the browser a fresh cookie, never
the link itself.
"""

from __future__ import annotations

import hmac
import secrets
from functools import lru_cache

from sqlalchemy import Connection, bindparam, select, update

from backend.models import Respondent
from backend.tokens import sign, unsign

RESPONDENT_COOKIE = "dl_respondent"
RESUME_NONCE_BYTES = 16
_RESPONDENTS = Respondent.__table__
_SET_NONCE = (update(_RESPONDENTS).where(_RESPONDENTS.c.id == bindparam("respondent_key"))
              .values(resume_nonce=bindparam("nonce")))
_NONCE = select(_RESPONDENTS.c.resume_nonce).where(
    _RESPONDENTS.c.id == bindparam("respondent_key"))


def respondent_token(respondent_id: str, secret: str) -> str:
    return sign(respondent_id, secret, "respondent")


VERIFIED_COOKIES = 16_384
"""Respondent cookies whose verdict is remembered: every survey request presents one, and
checking its signature again (key derivation, two base64 decodes, an HMAC) took 45 µs of an
answer under cProfile (tests/bench/answer_cpu.py --profile). A cookie never changes its
verdict (it carries no expiry), so remembering it is exact; the bound keeps a flood of forged
cookies from growing the memory."""


@lru_cache(maxsize=VERIFIED_COOKIES)
def respondent_from_token(token: str | None, secret: str) -> str | None:
    """The respondent id if the cookie is authentic, else None."""
    return unsign(token, secret, "respondent")


def resume_token(conn: Connection, respondent_id: str, secret: str) -> str:
    """The token of this respondent's current resume link (a nonce is made the first time)."""
    nonce = conn.execute(_NONCE, {"respondent_key": respondent_id}).scalar()
    if nonce is None:
        nonce = rotate_resume_link(conn, respondent_id)
    return sign(f"{respondent_id}:{nonce}", secret, "resume")


def rotate_resume_link(conn: Connection, respondent_id: str) -> str:
    """A new nonce for the respondent: every link shown before stops working."""
    nonce = secrets.token_urlsafe(RESUME_NONCE_BYTES)
    conn.execute(_SET_NONCE, {"respondent_key": respondent_id, "nonce": nonce})
    return nonce


def respondent_from_resume_token(conn: Connection, token: str | None, secret: str,
                                 max_age_days: int) -> str | None:
    """The respondent id of the newest resume link, made at most ``max_age_days`` ago; None
    for a forged, expired or replaced link."""
    value = unsign(token, secret, "resume", max_age_s=max_age_days * 86_400)
    if value is None or value.count(":") != 1:
        return None
    respondent_id, nonce = value.split(":")
    stored = conn.execute(_NONCE, {"respondent_key": respondent_id}).scalar()
    if stored is None or not hmac.compare_digest(stored, nonce):
        return None
    return respondent_id
