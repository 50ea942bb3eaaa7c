"""``romsynth verify``: the independent checker of certificates (see ``checker``)."""

from romsynth.verify.checker import Check, VerifyReport, verify

__all__ = ["Check", "VerifyReport", "verify"]
