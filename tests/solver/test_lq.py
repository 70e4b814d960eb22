"""Linear-quadratic problems: the solver converges to the exact optimum of the same
discretised problem (dense linear solve of the quadratic in the grid inputs)."""

import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import Integrator, Solver, SolverOptions, Status


def dense_lq_optimum(A, B, q, r, pT, x0, N, h, scheme):
    """Exact minimiser of the discretised LQ cost, by a dense linear solve (NumPy only)."""
    nx, nu = B.shape
    f = sp.lq_f_np(nx, nu)
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    X0 = sp.np_rollout(f, x0, np.zeros((N, nu)), P, h, scheme)
    cols = []
    for k in range(N * nu):
        e = np.zeros(N * nu)
        e[k] = 1.0
        cols.append((sp.np_rollout(f, np.zeros(nx), e.reshape(N, nu), P, h, scheme)).ravel())
    M = np.array(cols).T  # vec(X) = vec(X0) + M vec(U)
    wt = sp.trap_weights(N, h)
    Qbig = np.kron(np.diag(wt), np.diag(q))
    Qbig[-nx:, -nx:] += np.diag(pT)
    Rbig = np.kron(np.diag(wt), np.diag(r))
    H = M.T @ Qbig @ M + Rbig
    b = M.T @ Qbig @ X0.ravel()
    return np.linalg.solve(H, -b).reshape(N, nu), P


def random_stable_system(seed=3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((4, 4))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(4)
    B = rng.standard_normal((4, 2))
    return A, B


def planar_double_integrator():
    """Two decoupled double integrators (a point mass in the plane): x = [p1, v1, p2, v2]."""
    A1 = np.array([[0.0, 1.0], [0.0, 0.0]])
    B1 = np.array([[0.0], [1.0]])
    return np.kron(np.eye(2), A1), np.kron(np.eye(2), B1)


# The double integrator is used in its planar form so that both cases share one compiled
# kernel (nx = 4, nu = 2): the test suite compiles less.
CASES = {
    "double_integrator": (*planar_double_integrator(), np.array([1.0, 0.1, 0.5, 0.2]),
                          np.array([0.1, 0.3]), np.array([2.0, 1.0, 1.0, 0.5]),
                          np.array([1.0, -0.5, -0.3, 0.2])),
    "random_4x2": (*random_stable_system(), np.array([1.0, 2.0, 0.5, 1.0]),
                   np.array([0.2, 0.1]), np.array([1.0, 1.0, 1.0, 1.0]),
                   np.array([1.0, -1.0, 0.5, 2.0])),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_lq_matches_dense_discrete_optimum(case):
    A, B, q, r, pT, x0 = CASES[case]
    N, T = 21, 2.0
    u_ref, P = dense_lq_optimum(A, B, q, r, pT, x0, N, T / (N - 1), "HEUN")
    opt = SolverOptions(horizon=T, dt=0.05, n_hor=N, max_grad_iter=3000, convergence_check=True,
                        convergence_gradient_rel_tol=1e-12, integrator=Integrator.HEUN)
    solver = Solver(sp.lq_problem(*B.shape), opt)
    res = solver.step(x0, P)
    assert res.ok
    assert Status.GRADIENT_CONVERGED in res.status
    rel = np.max(np.abs(res.u - u_ref)) / np.max(np.abs(u_ref))
    assert rel < 1e-4, rel
    # the predicted trajectory is the NumPy rollout of the returned input
    X = sp.np_rollout(sp.lq_f_np(*B.shape), x0, res.u, P, T / (N - 1), "HEUN")
    np.testing.assert_allclose(res.x, X, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.unext, res.u[0])


def test_lq_gradient_of_discretised_cost_is_exact():
    """The adjoint gradient equals the finite-difference gradient of the discretised cost."""
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T = 11, 1.0
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    opt = SolverOptions(horizon=T, dt=0.05, n_hor=N)
    solver = Solver(sp.lq_problem(4, 2), opt)
    U = np.random.default_rng(0).standard_normal((N, 2))
    J, Ja, grad = solver.evaluate(x0, P, U)
    assert pytest.approx(Ja) == J
    fd = sp.fd_gradient(solver, x0, P, U)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-8)
