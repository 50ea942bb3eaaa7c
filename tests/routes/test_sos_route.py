"""The SOS route (romsynth.routes.sos): agreement with the LMI route on linear error
dynamics, exact certificates for polynomial closed loops, honest failures.

Claimed certificates are re-verified with sympy, independently of romsynth.sos.check.
"""

from __future__ import annotations

import dataclasses
import time
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from romsynth.routes.lmi import BoundedRealProgram
from romsynth.routes.sos import SosSimulationProgram, check_solution
from romsynth.sos import program as program_module

z1, z2, z3 = sp.symbols("z1 z2 z3", real=True)


def frac(q: Fraction) -> sp.Rational:
    return sp.Rational(q.numerator, q.denominator)


def gram_expr(variables, proof) -> sp.Expr:
    m = sp.Matrix([sp.Mul(*[s**e for s, e in zip(variables, a, strict=True)]) for a in proof.basis])
    G = sp.Matrix([[frac(q) for q in row] for row in proof.gram])
    assert G.is_positive_semidefinite
    return sp.expand((m.T * G * m)[0])


def assert_lyap1_is_true(check, z):
    """V - z'Pz == m'Gm exactly, G PSD, and P - C'C >= 0 was proved."""
    P = sp.Matrix([[frac(q) for q in row] for row in check.P])
    zv = sp.Matrix(z)
    assert sp.expand(check.V - (zv.T * P * zv)[0] - gram_expr(z, check.lyap1)) == 0
    assert check.lyap1_matrix.holds


def linear_f(A, z):
    return [sum(sp.nsimplify(A[i][j]) * z[j] for j in range(len(z))) for i in range(len(z))]


# -- linear error dynamics: same gamma as the bounded-real LMI ---------------------------


@pytest.mark.parametrize(
    "A, E, C, decays",
    [
        ([[0, 1], [-4, -3]], [[0], [1]], [[1, 0]], (0.5, 1.5)),  # double integrator, PD loop
        (
            [[-2, 1, 0], [0, -1, 1], [Fraction(1, 2), 0, -3]],
            [[1, 0], [0, 1], [1, 1]],
            [[1, 0, 0], [0, 1, 0]],
            (0.4, 1.2),
        ),
    ],
)
def test_degree_two_matches_the_bounded_real_lmi(A, E, C, decays):
    z = (z1, z2, z3)[: len(A)]
    lmi = BoundedRealProgram(
        np.array(A, dtype=float), np.array(E, dtype=float), np.array(C, dtype=float)
    )
    sos = SosSimulationProgram(linear_f(A, z), E, C, z, degree=2)
    for decay in decays:
        lmi_answer, lmi_check = lmi.solve_checked(decay)
        answer, check = sos.solve_checked(decay)
        assert lmi_check is not None and lmi_check.holds
        assert check is not None and check.holds and check.label == "sdp+check"
        assert answer.gamma == pytest.approx(lmi_answer.gamma, rel=1e-3)
        assert float(check.gamma) >= answer.gamma
        assert_lyap1_is_true(check, z)


def test_quadratic_route_without_disturbance_maximises_a_margin():
    A = [[0, 1], [-2, -2]]
    sos = SosSimulationProgram(linear_f(A, (z1, z2)), np.zeros((2, 0)), [[1, 0]], (z1, z2), 2)
    assert not sos.with_disturbance
    answer, check = sos.solve_checked(1.0)
    assert check is not None and check.holds
    assert answer.gamma == 0.0 and check.gamma == 0
    # lyap2 alone proves Vdot <= -lambda V: the polynomial -grad V . f - lambda V is SOS.
    V = check.V
    vdot = sp.diff(V, z1) * z2 + sp.diff(V, z2) * (-2 * z1 - 2 * z2)
    assert sp.expand(-vdot - frac(check.decay) * V - gram_expr((z1, z2), check.lyap2)) == 0


def test_quartic_V_on_linear_dynamics_needs_w_multipliers_and_matches_quadratic():
    f = linear_f([[0, 1], [-4, -3]], (z1, z2))
    quadratic = SosSimulationProgram(f, [[0], [1]], [[1, 0]], (z1, z2), 2)
    quartic = SosSimulationProgram(f, [[0], [1]], [[1, 0]], (z1, z2), 4, bounds=[1, 1])
    assert quartic.multipliers_in_w  # 2d - 1 = 3 > deg f = 1 (module docstring)
    a2, c2 = quadratic.solve_checked(1.0)
    a4, c4 = quartic.solve_checked(1.0)
    assert c2.holds and c4.holds
    assert a4.gamma == pytest.approx(a2.gamma, rel=1e-3)  # quadratic V is optimal here


# -- polynomial closed loops -------------------------------------------------------------


def test_cubic_scalar_loop_is_certified_on_a_box():
    f = [-z1 - z1**3]
    sos = SosSimulationProgram(f, [[1]], [[1]], (z1,), degree=4, bounds=[2])
    answer, check = sos.solve_checked(1.0)
    assert check is not None and check.holds and check.label == "sdp+check"
    assert answer.solver in ("CLARABEL", "SCS")
    # V >= ||C z||^2 and the decay inequality, re-verified with sympy:
    assert_lyap1_is_true(check, (z1,))
    w = answer.solution.grams["lyap2"].variables[1]
    s = gram_expr((z1, w), check.multipliers[0])
    lyap2 = (
        -sp.diff(check.V, z1) * (f[0] + w)
        - frac(check.decay) * check.V
        + frac(check.gamma) * w**2
        - s * (4 - z1**2)
    )
    assert sp.expand(lyap2 - gram_expr((z1, w), check.lyap2)) == 0
    # The linear part alone needs gamma >= 1 / (2 - lambda) = 1.
    assert 1.0 <= answer.gamma < 1.01
    assert all(c.is_Rational for c in sp.Poly(check.V, z1).coeffs())


def test_scs_backend_and_fallback_are_recorded(monkeypatch):
    f = [-z1 - z1**3]
    scs = SosSimulationProgram(f, [[1]], [[1]], (z1,), degree=4, bounds=[2], solver="scs")
    answer, check = scs.solve_checked(1.0)
    assert answer.attempts[0].startswith("SCS")
    assert check.holds and answer.solver == "SCS"  # SCS's larger margin (1e-4) passes
    # An SCS cut off after 5 iterations gives no checkable answer: clarabel takes over.
    monkeypatch.setitem(program_module.SOLVER_OPTIONS, "SCS", {"max_iters": 5})
    cut = SosSimulationProgram(f, [[1]], [[1]], (z1,), degree=4, bounds=[2], solver="scs")
    answer, check = cut.solve_checked(1.0)  # a fresh program: no warm start
    assert answer.solver == "CLARABEL" and check.holds
    assert len(answer.attempts) == 2 and answer.attempts[1].endswith("sdp+check")


def test_two_state_cubic_damping_loop_degree_four():
    f = [z2, -z1 - z2 - z2**3]
    sos = SosSimulationProgram(f, [[0], [1]], [[1, 0]], (z1, z2), degree=4, bounds=[2, 2])
    answer, check = sos.solve_checked(0.5)
    assert check is not None and check.holds
    assert [m.holds for m in check.multipliers] == [True, True]
    assert check.bounded == (0, 1)
    assert_lyap1_is_true(check, (z1, z2))
    assert answer.seconds < 5


def test_infeasible_decay_is_not_certified():
    # zdot = -z - z^3 + w: near 0 the decay of any V is at most 2.
    sos = SosSimulationProgram([-z1 - z1**3], [[1]], [[1]], (z1,), degree=4, bounds=[2])
    answer, check = sos.solve_checked(2.5)
    assert check is None or not check.holds
    assert not answer.found or check is not None


def test_tampered_answer_fails_the_exact_check():
    f = [-z1 - z1**3]
    sos = SosSimulationProgram(f, [[1]], [[1]], (z1,), degree=4, bounds=[2])
    answer, check = sos.solve_checked(1.0)
    assert check.holds
    halved = dataclasses.replace(answer, V=answer.V * 0.5)  # now V < z'P_low z
    assert not check_solution(halved, *sos.exact_data).holds
    cheaper = dataclasses.replace(answer, gamma=answer.gamma * 0.9)  # lyap2 breaks
    assert not check_solution(cheaper, *sos.exact_data).lyap2.holds


def test_decay_parameter_is_resolved_without_recompiling():
    f = [z2, -z1 - z2 - z2**3]
    sos = SosSimulationProgram(
        f, [[0], [1]], [[1, 0]], (z1, z2), degree=4, bounds=[2, 2], solver="clarabel"
    )
    sos.solve(0.3)
    problem = sos.program.problem("CLARABEL")
    compiled = problem._cache.param_prog
    gammas = [sos.solve(decay).gamma for decay in (0.5, 0.8)]
    assert sos.program.builds == 1
    assert sos.program.problem("CLARABEL") is problem
    assert compiled is not None and problem.is_dcp(dpp=True)
    assert problem._cache.param_prog is compiled
    assert gammas[0] < gammas[1]  # a faster decay costs more gain


def test_refusals():
    with pytest.raises(ValueError, match="rational"):
        SosSimulationProgram([-0.5 * z1], [[1]], [[1]], (z1,), 2)
    with pytest.raises(ValueError, match="vanish"):
        SosSimulationProgram([-z1 + 1], [[1]], [[1]], (z1,), 2)
    with pytest.raises(ValueError, match="even"):
        SosSimulationProgram([-z1], [[1]], [[1]], (z1,), 3)
    with pytest.raises(ValueError, match="positive"):
        SosSimulationProgram([-z1], [[1]], [[1]], (z1,), 2, bounds=[0])


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 4, 6])
@pytest.mark.parametrize("solver", ["clarabel", "scs"])
def test_quartic_route_times(n, solver, capsys):
    rng = np.random.default_rng(1)
    z = sp.symbols(f"e1:{n + 1}")
    A = np.round(rng.standard_normal((n, n)) * 4) / 4
    A = np.round((A - (max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)) * 4) / 4
    cubic = n < 6  # n = 6 with a cubic drift is too large for the default suite of backends
    f = [
        sum(sp.Rational(int(A[i, j] * 4), 4) * z[j] for j in range(n)) - (z[i] ** 3 if cubic else 0)
        for i in range(n)
    ]
    E = [[1] if i == n - 1 else [0] for i in range(n)]
    C = [[1] + [0] * (n - 1)]
    start = time.perf_counter()
    sos = SosSimulationProgram(f, E, C, z, 4, bounds=[2] * n, solver=solver)
    built = time.perf_counter() - start
    decay = -max(np.linalg.eigvals(A).real)
    answer, check = sos.solve_checked(decay)
    with capsys.disabled():
        sizes = {k: g.size for k, g in sos.program.grams.items() if not k.startswith("s_")}
        print(
            f"\nn={n} {'cubic' if cubic else 'linear'} {solver}: Grams {sizes}, build "
            f"{built:.2f} s, solve {answer.seconds:.2f} s by {answer.solver}, gamma "
            f"{answer.gamma}, {check.label if check else 'no answer'}"
        )
    assert check is not None and check.holds
