"""Energy terms of the tracker, one module each.

Every term is a weighted sum of squared residuals of the pose and implements :class:`Term`:
``refresh`` re-finds what a solve holds fixed (correspondences, weights), ``energy`` evaluates
the term with those fixed and ``linearize`` gives its Gauss-Newton normal equations. The solver
sums the terms it is given, so a new term is one new module here.
"""

from tracking.terms.base import NormalEquations, Term

__all__ = ["NormalEquations", "Term"]
