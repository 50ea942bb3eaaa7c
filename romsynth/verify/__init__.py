"""``romsynth verify``: the independent checker of certificates.

:func:`verify` (``checker``) re-establishes every claim of a ``certificate.json`` from the
problem file, one claim group per module; each module's docstring names the claims it
re-checks and the paper's equations:

- ``checker``: the entry point, the report, and the table of recorded proof kinds;
- ``session``: the state of one run, its checks and the readers of exact records;
- ``claims``: exact twins, status, labels, hypotheses, sentences, numbers in prose;
- ``dynamics``: the error dynamics A, E, C (and phi), coordinates and w;
- ``sector``: the local route's sector bound on phi (L, L_w or the rows L_ij);
- ``lmis``: eq. (lyap1) and eq. (lyap2), their sector forms, the SOS Gram identities;
- ``theorem``: Definition 1 and Theorem 2 in exact rationals, Omega_beta in D, w in box;
- ``bounds``: delta (over the ellipsoid when d depends on z), A0, A1, A2, ISSf separation;
- ``start``: the start in W; ``code``: the code folder; ``negative``: a negative verdict;
- ``problem``: the problem, model and filter the certificate speaks about;
- ``rational`` and ``enclose``: verify's own exact and interval arithmetic.

verify imports nothing from the synthesis side (``romsynth.interface``, ``routes``,
``theorem``, ``pipeline``, ``sos``, ``bounds``, ``api``, ``romsynth.core.exact``) and no
solver; a test enforces this. It shares with certify only what the certificate speaks
about: the problem reader (``romsynth.spec``), the symbolic model (``romsynth.model``), the
filter (``romsynth.filters``) and the certificate's format and sentences
(``romsynth.certificate``).

Deliberate re-implementations. What verify computes again on its own, instead of
importing it, so that a bug on the synthesis side is not confirmed by the code that checks
it (a duplicate-code finding between these pairs is this, by design):

- ``enclose``: sound ball arithmetic (python-flint ``arb``), degree-2 Taylor models, the
  best-first branch and bound (sup, inf, norms, spectral norms) and the exact LDL' map of
  an ellipsoid; mirrors ``romsynth.bounds`` (``compiler``, ``interval``, ``affine``,
  ``_search``, ``_objectives``, ``ellipsoid``), which shares its public names (``sup``,
  ``inf``, ``sup_abs``, ``sup_norm``, ``sup_spectral_norm``);
- ``rational``: exact rational matrices, Sylvester's criterion and the exact PSD test by
  symmetric elimination; mirrors ``romsynth.core.exact`` (``block``,
  ``is_positive_definite``) and ``romsynth.sos.check`` (``is_psd_exact``);
- ``dynamics``: the error dynamics, by ``linear_eq_to_matrix`` and an exact
  pseudo-inverse, or by ``linsolve`` on the declared chart (its invariance re-checked) and
  differentiation at (0, 0); mirrors ``romsynth.model.error_dynamics`` and
  ``romsynth.routes.local`` (``local_error_dynamics``);
- ``sector``: the sector constants L, L_w and the entries L_ij, re-bounded; mirrors
  ``romsynth.routes.local`` (``sector_bound``, ``row_sector_bounds``);
- ``lmis``: the matrices of eq. (lyap1), eq. (lyap2) and their S-procedure forms
  (norm, joint, row-wise, with Cauchy-Schwarz weights m_i), and the SOS identities rebuilt
  as sympy polynomials over QQ; mirrors ``romsynth.routes.lmi``, ``romsynth.routes.sector``
  (``check_*_solution``, ``row_weights``), ``romsynth.routes.sos`` and
  ``romsynth.sos.check`` (``gram_polynomial``, ``check_gram``);
- ``bounds``: the quantities bounded (J_kappa (f + g kappa), J_kappa g, J_kappa,
  max(||L_g h||^2, -b), d) and the rebuild of d on z, x = Phi(y, z, r), r = kappa(y),
  r_ff = J_kappa (f + g psi); mirrors ``romsynth.theorem.region`` (``bounds_over``,
  ``delta_on_y``, ``delta_on_z``, ``delta_over_ellipsoid``);
- ``theorem``: the Theorem 2 arithmetic (wbar, iota, mu_max, alpha_max, c, the rational
  sqrt bounds) and Omega_beta in D; mirrors ``romsynth.theorem.arithmetic`` and the domain
  conditions of ``romsynth.theorem.records``;
- ``start``: h(pi(x0)) and V(x0) enclosed at the start; mirrors ``romsynth.theorem.start``;
- ``negative``: the decay precondition by exact Routh-Hurwitz determinants; mirrors the
  eigenvalue test of the LMI route (``romsynth.routes.lmi.max_decay``).
"""

from romsynth.verify.checker import Check, VerifyReport, verify

__all__ = ["Check", "VerifyReport", "verify"]
