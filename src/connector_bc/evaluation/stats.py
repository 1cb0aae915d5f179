"""Statistics of success rates: the Wilson interval of one rate and an exact paired test of two.

Every success rate the product reports carries its 95 % Wilson score interval (Wilson 1927; Brown,
Cai and DasGupta 2001 recommend it over the normal approximation for the small n and the rates
near 0 or 1 that a 30- or 100-pose evaluation gives). Two rows evaluated on the same start poses
are compared pose by pose with McNemar's exact test: only the discordant poses (one row inserts,
the other does not) carry information, and under "no difference" each is a fair coin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


def wilson(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a binomial proportion, as fractions."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _binomial_cdf_half(k: int, n: int) -> float:
    """P(X <= k) for X ~ Binomial(n, 1/2), exactly (math.comb: no scipy in the pins)."""
    return sum(math.comb(n, i) for i in range(k + 1)) / 2**n


@dataclass(frozen=True)
class PairedTest:
    """McNemar's exact test of two rows on the same poses."""

    n: int
    """Poses both rows ran."""
    only_a: int
    """Poses row A inserted and row B did not."""
    only_b: int
    p_value: float
    """Two-sided exact p (the binomial test on the discordant poses)."""

    @property
    def delta_points(self) -> float:
        """SR(A) - SR(B) in percentage points, on the paired poses."""
        return 100.0 * (self.only_a - self.only_b) / self.n if self.n else 0.0

    def holds(self, alpha: float = 0.05) -> bool:
        return self.p_value < alpha

    def verdict(self, a: str = "A", b: str = "B", alpha: float = 0.05) -> str:
        """One line: the difference, the discordant counts and whether it holds at ``alpha``."""
        word = "holds" if self.holds(alpha) else "does not hold"
        return (f"{a} - {b} = {self.delta_points:+.1f} points on {self.n} paired poses ({self.only_a} inserted "
                f"by {a} only, {self.only_b} by {b} only; McNemar exact p = {self.p_value:.3g}): {word} at "
                f"p < {alpha:g}")


def mcnemar(a: Sequence[bool], b: Sequence[bool]) -> PairedTest:
    """McNemar's exact test of two outcome lists over the same poses, in the same order."""
    if len(a) != len(b):
        raise ValueError(f"mcnemar: {len(a)} and {len(b)} outcomes; a paired test needs the same poses")
    only_a = sum(1 for x, y in zip(a, b) if x and not y)
    only_b = sum(1 for x, y in zip(a, b) if y and not x)
    discordant = only_a + only_b
    p = 1.0 if discordant == 0 else min(1.0, 2 * _binomial_cdf_half(min(only_a, only_b), discordant))
    return PairedTest(len(a), only_a, only_b, p)


__all__ = ["PairedTest", "mcnemar", "wilson"]
