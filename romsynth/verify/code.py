"""The code folder beside the certificate (certificate doc, "The certificate digest").

Claim re-checked: ``code_folder``: when ``DIR/code/`` sits beside the certificate, every
file in it carries the certificate digest and hashes to ``code.files`` (DIFFERS, MISSING,
UNLISTED or DIGEST otherwise, with the file names). The comparison is
``romsynth.certificate.digest.check_code_folder``, shared with ``romsynth emit``: the
digest is defined by the certificate's format, and proves nothing by itself.
"""

from __future__ import annotations

from romsynth.verify.session import Session

__all__ = ["check_code"]


def check_code(ck: Session) -> None:
    """The code folder beside the certificate carries its digest, file by file."""
    from romsynth.certificate.digest import check_code_folder

    if ck.certificate_path is None:
        return
    found = check_code_folder(ck.certificate_path)
    ck.record(
        "code_folder",
        found.ok,
        found.detail if found.present else f"{found.detail}: nothing to compare",
        "code.files" if not found.ok else "",
    )
