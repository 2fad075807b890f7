"""Test the paper's claims about the noise study on its rows, claim by claim.

Everything is computed from the per-setting rows (counts, means and standard
deviations over the successful attempts), so a verdict can be recomputed
from the JSON file alone.

- Trend with noise: least-squares slope of the individual values against
  sigma, with a heteroscedasticity-robust (HC0) standard error, from the rows'
  per-level moments. A trend counts when its slope has the claimed sign and
  lies at least ``Z`` standard errors from 0, for every alpha/beta pair.
- Effect of alpha (pair (2, 1) against (1, 1)) and of beta ((1, 2) against
  (1, 1)): the difference of the means at each noise level of both kinds. The
  paper says "consistently", so it must have the claimed sign at every level,
  and the difference pooled over levels must lie ``Z`` standard errors from 0.
- Failures: the failure rate and the noise levels where failures occur; without
  any failure, where they occur is undecided ("no failures to locate"), not held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Z = 3.0
"""Standard errors a trend or difference must clear (about 0.3 % two-sided)."""

RARE = 0.01
"""Largest failure rate still called rare (the paper: 14 / 42,000 = 0.033 %)."""


@dataclass
class Claim:
    """One claim and what the rows say about it.

    Attributes:
        claim: The claim, as the paper makes it.
        held: Whether the rows support it; None when they hold no evidence either way.
        evidence: The figures the verdict rests on.
        details: Per-setting figures.
        undecided: The verdict reported when ``held`` is None (says why there is no evidence).
    """

    claim: str
    held: bool | None
    evidence: str
    details: list[str] = field(default_factory=list)
    undecided: str = "no evidence either way"

    @property
    def verdict(self) -> str:
        if self.held is None:
            return self.undecided
        return "held" if self.held else "did not hold"

    def as_dict(self) -> dict:
        return {"claim": self.claim, "verdict": self.verdict, "evidence": self.evidence, "details": self.details}


def _key(row):
    return row["noise"], float(row["alpha"]), float(row["beta"])


def _series(rows, noise, alpha, beta, metric):
    out = []
    for r in sorted((r for r in rows if _key(r) == (noise, alpha, beta)), key=lambda r: r["sigma"]):
        n = int(r["successes"])
        mean, std = r[f"{metric}_mean"], r[f"{metric}_std"]
        if n > 0 and mean is not None:
            out.append((float(r["sigma"]), n, float(mean), float(std or 0.0)))
    return out


def trend(series) -> tuple[float, float]:
    """(slope, z) of the values against sigma; z = slope / HC0 standard error (inf if exact)."""
    total = sum(n for _, n, _, _ in series)
    if len(series) < 2 or total < 3:
        return math.nan, math.nan
    xbar = sum(n * x for x, n, _, _ in series) / total
    ybar = sum(n * m for _, n, m, _ in series) / total
    sxx = sum(n * (x - xbar) ** 2 for x, n, _, _ in series)
    if sxx == 0:
        return math.nan, math.nan
    slope = sum(n * (x - xbar) * (m - ybar) for x, n, m, _ in series) / sxx
    intercept = ybar - slope * xbar
    var = 0.0
    for x, n, m, s in series:
        population_var = s * s * (n - 1) / n if n > 1 else 0.0
        rss = n * (population_var + (m - intercept - slope * x) ** 2)
        var += (x - xbar) ** 2 * rss
    se = math.sqrt(var) / sxx
    if se == 0:
        return slope, math.copysign(math.inf, slope) if slope else 0.0
    return slope, slope / se


def _trend_claim(rows, text, noise, metric, sign, pairs) -> Claim:
    details, ok = [], 0
    for alpha, beta in pairs:
        series = _series(rows, noise, alpha, beta, metric)
        slope, z = trend(series)
        good = math.isfinite(slope) and slope * sign > 0 and abs(z) >= Z
        ok += good
        first, last = (series[0], series[-1]) if series else ((math.nan,) * 4,) * 2
        details.append(
            f"({alpha:g},{beta:g}): {metric} {first[2]:.3f} at sigma {first[0]:g} -> {last[2]:.3f} at {last[0]:g}, "
            f"slope {slope:+.3g}/m (z {z:+.1f}) {'yes' if good else 'no'}"
        )
    held = ok == len(pairs) and len(pairs) > 0
    evidence = f"{ok} of {len(pairs)} alpha/beta pairs show a significant {'rise' if sign > 0 else 'fall'}"
    return Claim(text, held, evidence, details)


def _difference_claim(rows, text, pair, reference, metric, sign, kinds) -> Claim:
    diffs, details = [], []
    right = total = 0
    for noise in kinds:
        a = {x: (n, m, s) for x, n, m, s in _series(rows, noise, *pair, metric)}
        b = {x: (n, m, s) for x, n, m, s in _series(rows, noise, *reference, metric)}
        cells = []
        for sigma in sorted(set(a) & set(b)):
            (na, ma, sa), (nb, mb, sb) = a[sigma], b[sigma]
            d = ma - mb
            se2 = sa * sa / na + sb * sb / nb
            diffs.append((d, se2))
            total += 1
            right += d * sign > 0
            cells.append(f"{d:+.3f}")
        details.append(f"{noise}: mean {metric} ({pair[0]:g},{pair[1]:g}) - ({reference[0]:g},{reference[1]:g}) "
                       f"per sigma level: " + ", ".join(cells))
    if not diffs:
        return Claim(text, False, "no comparable settings in the data", details)
    pooled = sum(d for d, _ in diffs) / len(diffs)
    se = math.sqrt(sum(s for _, s in diffs)) / len(diffs)
    z = pooled / se if se > 0 else math.copysign(math.inf, pooled) if pooled else 0.0
    held = right == total and pooled * sign > 0 and abs(z) >= Z
    evidence = f"claimed sign at {right} of {total} levels; pooled difference {pooled:+.4f} (z {z:+.1f})"
    return Claim(text, held, evidence, details)


def evaluate(rows: list[dict]) -> list[Claim]:
    """The paper's claims (Sec. V-A-2), tested on ``rows``; claims without data are left out."""
    kinds = [k for k in ("isotropic", "cylindrical") if any(r["noise"] == k for r in rows)]
    pairs = sorted({(float(r["alpha"]), float(r["beta"])) for r in rows})
    claims = []
    for noise in kinds:
        claims.append(_trend_claim(rows, f"insertion delay grows with {noise} noise", noise, "delay", +1, pairs))
    if "isotropic" in kinds:
        claims.append(_trend_claim(rows, "insertion quality worsens (distance grows) with isotropic noise",
                                   "isotropic", "quality", +1, pairs))
    if "cylindrical" in kinds:
        claims.append(_trend_claim(rows, "insertion quality improves (distance shrinks) with cylindrical noise",
                                   "cylindrical", "quality", -1, pairs))
    if (1.0, 1.0) in pairs and (2.0, 1.0) in pairs:
        claims.append(_difference_claim(rows, "larger alpha gives better quality: (2,1) crosses closer than (1,1)",
                                        (2.0, 1.0), (1.0, 1.0), "quality", -1, kinds))
        claims.append(_difference_claim(rows, "larger alpha gives a longer delay: (2,1) slower than (1,1)",
                                        (2.0, 1.0), (1.0, 1.0), "delay", +1, kinds))
    if (1.0, 1.0) in pairs and (1.0, 2.0) in pairs:
        claims.append(_difference_claim(rows, "larger beta gives worse quality: (1,2) crosses farther than (1,1)",
                                        (1.0, 2.0), (1.0, 1.0), "quality", +1, kinds))
        claims.append(_difference_claim(rows, "larger beta gives a shorter delay: (1,2) faster than (1,1)",
                                        (1.0, 2.0), (1.0, 1.0), "delay", -1, kinds))
    claims.append(_failure_claim(rows))
    return claims


def _failure_claim(rows) -> Claim:
    attempts = sum(int(r["trajectories"]) for r in rows)
    failures = sum(int(r["trajectories"]) - int(r["successes"]) for r in rows)
    top = max(float(r["sigma"]) for r in rows)
    where = {}
    for r in rows:
        f = int(r["trajectories"]) - int(r["successes"])
        if f:
            where[float(r["sigma"])] = where.get(float(r["sigma"]), 0) + f
    rate = failures / attempts if attempts else math.nan
    located = ", ".join(f"{n} at sigma {s:g}" for s, n in sorted(where.items())) or "none"
    evidence = (f"{failures} failures in {attempts} attempts ({100 * rate:.3f} %; paper: 14 in 42,000, all at "
                f"sigma 0.3); where: {located}")
    text = "failures are rare and occur only at the highest noise"
    if failures == 0:
        # Rare, trivially; but where failures occur cannot be judged without any (all() over none is no evidence).
        return Claim(text, None, evidence, undecided="no failures to locate")
    held = rate < RARE and all(s == top for s in where)
    return Claim(text, held, evidence)
