"""Validation by simulation: trying to refute a certificate, and the nominal run."""
