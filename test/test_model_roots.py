"""Brent's method of :mod:`model.roots` against ``scipy.optimize.brentq`` (the reference it
replaces to keep scipy.optimize out of the flutter command's start-up)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from aeroelastic_ros.model.roots import brent

CASES = {
    "cubic": (lambda x: x**3 - 2 * x - 5, 2.0, 3.0),
    "cos": (lambda x: math.cos(x) - x, 0.0, 1.0),
    "exp": (lambda x: math.exp(x) - 1e-3, -10.0, 5.0),
    "triple root": (lambda x: (x - 1.0) ** 3, 0.0, 3.0),
    "atan": (lambda x: math.atan(x - 0.3), -20.0, 100.0),
    "beam": (lambda x: 1 + np.cos(x) * np.cosh(x), 1.5, 2.5),  # β₁ of the bending mode
    "step": (lambda x: x - 1e-9 if x > 0 else -1.0, -1.0, 1.0),
    "tanh": (lambda x: math.tanh(50 * (x - 0.7)), 0.0, 1.0),
}


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("xtol", [2e-12, 1e-10, 1e-6])
def test_brent_agrees_with_scipy(name, xtol):
    f, a, b = CASES[name]
    calls = {"ours": 0, "scipy": 0}

    def counted(key):
        def g(x):
            calls[key] += 1
            return f(x)

        return g

    ours = brent(counted("ours"), a, b, xtol=xtol, rtol=1e-14)
    ref = brentq(counted("scipy"), a, b, xtol=xtol, rtol=1e-14, maxiter=500)
    assert isinstance(ours, float)
    assert abs(ours - ref) <= 2 * (xtol + 1e-14 * abs(ref))
    assert calls["ours"] <= calls["scipy"] + 2


def test_brent_refuses_a_bracket_without_a_sign_change():
    with pytest.raises(ValueError, match="same sign"):
        brent(lambda x: x * x + 1.0, -1.0, 1.0)


def test_brent_returns_an_end_that_is_a_root():
    assert brent(lambda x: x - 2.0, 2.0, 5.0) == 2.0
    assert brent(lambda x: x - 5.0, 2.0, 5.0) == 5.0
