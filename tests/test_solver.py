"""foot.model.solver.levenberg_marquardt: the damping that follows the gain ratio, on a
problem whose answer is known (Rosenbrock's valley, minimum at (1, 1))."""
import numpy as np
import pytest

from foot.model.solver import Layout, levenberg_marquardt


class Rosenbrock:
    """r = (10 (y - x^2), 1 - x) in the shape-latent slots of a one-latent layout, counting
    the residual evaluations (one per tried step, one per iteration) and the iterations."""

    layout = Layout(1)

    def __init__(self):
        self.residual_calls = self.iterations = 0

    def update(self, theta):
        pass

    def residuals(self, theta):
        self.residual_calls += 1
        x, y = theta[:2]
        return np.array([10.0 * (y - x * x), 1.0 - x])

    def jacobian(self, theta, latents=True):
        self.iterations += 1
        J = np.zeros((2, self.layout.size))
        J[0, 0], J[0, 1], J[1, 0] = -20.0 * theta[0], 10.0, -1.0
        return J


STARTS = ([-1.2, 1.0], [2.0, -1.0], [-2.0, 3.0])


@pytest.mark.parametrize("start", STARTS)
def test_the_minimum_of_the_valley(start):
    prob, theta = Rosenbrock(), np.zeros(9)
    theta[:2] = start
    free = np.zeros(9, bool)
    free[:2] = True
    got, cost = levenberg_marquardt(prob, theta, free, 200, rtol=1e-12)
    np.testing.assert_allclose(got[:2], [1.0, 1.0], atol=1e-6)
    assert cost < 1e-12
    np.testing.assert_array_equal(got[2:], 0.0)  # what is not free stays


def test_steps_tried_per_iteration():
    """Cutting lambda by 3 after every accepted step made the next try fail about every
    other iteration (FOCUS-O on make demo's scene: 38 tries in 19 iterations); following the
    gain ratio the three starts take 1.8 tries an iteration where the fixed cut took 3.1."""
    tries = iterations = 0
    for start in STARTS:
        prob, theta = Rosenbrock(), np.zeros(9)
        theta[:2] = start
        free = np.zeros(9, bool)
        free[:2] = True
        levenberg_marquardt(prob, theta, free, 200, rtol=1e-12)
        tries += prob.residual_calls - prob.iterations
        iterations += prob.iterations
    assert tries / iterations < 2.2
