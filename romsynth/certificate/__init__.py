"""The certificate: its records (conditions, constants), the strict reader of
``certificate.json``, its digest, and the sentences a reader sees (``explain``)."""
