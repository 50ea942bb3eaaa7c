"""The SOS layer: exact polynomials, Newton-polytope bases, SOS programs on cvxpy and exact
a posteriori checks of their Gram matrices (docs/method.md, sections 3, 4 and 7).

Importing this package does not import cvxpy (the solver is imported when an
:class:`SosProgram` is built), so the exact checks can run where no solver is installed.
"""

from romsynth.sos.basis import newton_basis
from romsynth.sos.bounds import UpperBound, sos_upper_bound
from romsynth.sos.check import GramProof, SosDecomposition, check_gram, sos_decomposition
from romsynth.sos.polynomials import LinearPolynomial, RationalPolynomial
from romsynth.sos.program import SosProgram, SosSolution

__all__ = [
    "GramProof",
    "LinearPolynomial",
    "RationalPolynomial",
    "SosDecomposition",
    "SosProgram",
    "SosSolution",
    "UpperBound",
    "check_gram",
    "newton_basis",
    "sos_decomposition",
    "sos_upper_bound",
]
