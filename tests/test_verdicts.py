"""Three-outcome verdicts: one-sided p-values by the normal approximation, Holm's step-down
correction, two one-sided tests of equivalence, and the counts a sentence is built from."""

import numpy as np
import pytest
from scipy.stats import norm

from egocp.conformal.verdicts import (CANNOT_TELL, EQUIVALENT, HOLDS, VerdictCounts, count_verdicts,
                                      family_verdicts, holm, one_sided_p, tost_p, verdict_sentence)


def test_holm_matches_a_hand_computed_example():
    # sorted: 0.001 (x5), 0.01 (x4), 0.02 (x3), 0.04 (x2), 0.30 (x1)
    # scaled: 0.005, 0.04, 0.06, 0.08, 0.30 -> running max: the same (already increasing)
    p = [0.04, 0.001, 0.30, 0.02, 0.01]
    np.testing.assert_allclose(holm(p), [0.08, 0.005, 0.30, 0.06, 0.04])
    # the running max matters: 3 * 0.02 = 0.06 > 2 * 0.025 = 0.05, so 0.025 gets 0.06 too
    np.testing.assert_allclose(holm([0.02, 0.025, 0.001, 0.3]), [0.06, 0.06, 0.004, 0.3])
    np.testing.assert_allclose(holm([0.6, 0.7]), [1.0, 1.0])             # 2 * 0.6 caps at 1
    np.testing.assert_allclose(holm([0.5, 0.3, 0.3]), [0.9, 0.9, 0.9])
    np.testing.assert_allclose(holm([np.nan, 0.01]), [1.0, 0.02])       # NaN counts as 1, stays in
    assert holm([]).shape == (0,)
    with pytest.raises(ValueError, match="^pvalues:"):
        holm([1.2])


def test_holm_rejects_what_the_textbook_step_down_rejects():
    rng = np.random.default_rng(0)
    for _ in range(50):
        p = rng.random(12) ** 3
        order = np.argsort(p)
        rejected = np.zeros(12, dtype=bool)
        for i, j in enumerate(order):                                  # reject while p_(i) <= a / (m - i)
            if p[j] > 0.05 / (12 - i):
                break
            rejected[j] = True
        np.testing.assert_array_equal(holm(p) <= 0.05, rejected)


def test_one_sided_p_is_the_normal_approximation():
    assert one_sided_p(0.80, 0.02, 0.85) == pytest.approx(norm.cdf(-2.5))
    assert one_sided_p(0.80, 0.02, 0.85, "greater") == pytest.approx(norm.sf(-2.5))
    np.testing.assert_array_equal(one_sided_p([0.8, 0.85, 0.9], 0.0, 0.85), [0.0, 1.0, 1.0])   # se 0
    np.testing.assert_array_equal(one_sided_p([np.nan, 0.5], [0.1, np.nan], 0.85), [1.0, 1.0])
    with pytest.raises(ValueError, match="^alternative:"):
        one_sided_p(0.8, 0.1, 0.85, "two-sided")
    with pytest.raises(ValueError, match="^se:"):
        one_sided_p(0.8, -0.1, 0.85)


def test_tost_on_constructed_estimates():
    # inside the band, well measured: both one-sided tests reject
    assert tost_p(0.90, 0.01, 0.9, 0.05) == pytest.approx(norm.sf(5.0))
    # off centre: the nearer edge decides, (0.93 - 0.95) / 0.01 = -2
    assert tost_p(0.93, 0.01, 0.9, 0.05) == pytest.approx(norm.cdf(-2.0))
    # inside the band but too uncertain; and outside the band however precise
    assert tost_p(0.90, 0.05, 0.9, 0.05) == pytest.approx(norm.sf(1.0))
    assert tost_p(0.96, 0.001, 0.9, 0.05) > 0.5
    with pytest.raises(ValueError, match="^margin:"):
        tost_p(0.9, 0.01, 0.9, 0.0)


def test_three_outcomes_with_holm_over_the_family():
    # Table 1's claim: Q4 below 0.85; equivalence with the target 0.9 within +-0.05
    est = [0.60, 0.80, 0.84, 0.90, 0.92, 0.905, 0.70]
    se = [0.03, 0.02, 0.02, 0.01, 0.01, 0.04, np.nan]
    v = family_verdicts(est, se, null=0.85, reference=0.9)
    # raw p of 0.80: Phi(-2.5) = 0.0062; Holm multiplies by up to 7, 0.0062 * 6 = 0.037 <= 0.05
    assert v.outcomes == (HOLDS, HOLDS, CANNOT_TELL, EQUIVALENT, EQUIVALENT, CANNOT_TELL, CANNOT_TELL)
    assert v.p_holm[1] == pytest.approx(6 * norm.cdf(-2.5))
    # a stricter family: 0.80 no longer holds at level 0.01
    assert family_verdicts(est, se, null=0.85, reference=0.9, level=0.01).outcomes[1] == CANNOT_TELL
    # 0.81 +- 0.02 holds alone (p = Phi(-2) = 0.023) but not in a family of 20 such cells
    alone = family_verdicts([0.81], [0.02], null=0.85).outcomes
    many = family_verdicts([0.81] * 20, [0.02] * 20, null=0.85).outcomes
    assert alone == (HOLDS,) and set(many) == {CANNOT_TELL}
    counts = v.counts()
    assert counts == VerdictCounts(2, 2, 3) and counts.total == 7
    assert v.sentence() == ("holds in 2 of 7 cells (Holm, level 0.05); equivalent within ±0.05 in 2; "
                            "cannot tell in the rest (3)")


def test_counts_and_sentence():
    assert count_verdicts([HOLDS, HOLDS, EQUIVALENT]) == VerdictCounts(2, 1, 0)
    assert verdict_sentence(VerdictCounts(2, 1, 0), unit="participants") == (
        "holds in 2 of 3 participants (Holm, level 0.05); equivalent within ±0.05 in 1; cannot tell in none")
    assert verdict_sentence(count_verdicts([]), level=0.1, margin=0.02) == (
        "holds in 0 of 0 cells (Holm, level 0.1); equivalent within ±0.02 in 0; cannot tell in none")
    with pytest.raises(ValueError, match="^outcomes:"):
        count_verdicts(["holds", "no difference"])
    with pytest.raises(ValueError, match="^level:"):
        family_verdicts([0.8], [0.1], null=0.85, level=0)
