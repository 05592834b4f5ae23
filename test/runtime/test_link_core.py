"""LinkCore: its rates against binomial bounds, its latency against the distribution it claims
(order statistics, Kolmogorov-Smirnov), reordering, seeded reproducibility, validation."""

import math

import numpy as np
import pytest
from scipy import stats

from wmr_controller.common.errors import ConfigError
from wmr_controller.runtime.link import NS, LinkCore, LinkSettings

N = 20_000
Z = 4.5  # binomial bound half-width in standard deviations


def run(settings, n=N, seed=7, spacing_ns=20_000_000):
    """Offer messages 0..n-1 every spacing_ns; return [(message, offer_ns, release_ns)]."""
    core = LinkCore(settings, seed)
    offered_at = {}
    out = []
    for i in range(n):
        now = i * spacing_ns
        offered_at.setdefault(i, now)
        core.offer(i, now)
        out += [(m, offered_at[m], now) for m in core.release(now)]
    end = n * spacing_ns + 120 * NS
    out += [(m, offered_at[m], end) for m in core.release(end)]
    return core, out


def released_exactly(settings, n, seed=7, spacing_ns=20_000_000):
    """Release times without polling error: ask at each pending release time."""
    core = LinkCore(settings, seed)
    out = []
    for i in range(n):
        core.offer(i, i * spacing_ns)
    while core.next_release_ns() is not None:
        t = core.next_release_ns()
        out += [(m, t) for m in core.release(t)]
    return core, out


def assert_binomial(k, trials, p):
    mean, sd = trials * p, math.sqrt(trials * p * (1 - p))
    assert abs(k - mean) <= Z * sd, f"{k} of {trials}, expected {mean:.0f} +- {Z * sd:.0f}"


def test_ideal_link_is_the_identity_with_no_delay():
    core, out = run(LinkSettings(), n=500)
    assert [m for m, _, _ in out] == list(range(500))
    assert all(t_in == t_out for _, t_in, t_out in out)
    assert core.pending == 0


@pytest.mark.parametrize("p", [0.05, 0.3, 0.9])
def test_drop_rate_is_binomial(p):
    core, out = run(LinkSettings(drop_rate=p))
    delivered = [m for m, _, _ in out]
    assert delivered == sorted(set(delivered))  # no reorder, no duplicate
    assert core.counts.dropped == N - len(delivered)
    assert_binomial(N - len(delivered), N, p)


def test_total_drop_and_no_drop():
    assert run(LinkSettings(drop_rate=1.0), n=1000)[1] == []
    assert len(run(LinkSettings(drop_rate=0.0), n=1000)[1]) == 1000


@pytest.mark.parametrize("p", [0.1, 0.5])
def test_duplicates_are_binomial_and_only_of_survivors(p):
    _, out = run(LinkSettings(duplicate_rate=p, drop_rate=0.2))
    counts = np.bincount([m for m, _, _ in out], minlength=N)
    assert counts.max() <= 2
    survivors = int(np.count_nonzero(counts))
    assert_binomial(N - survivors, N, 0.2)
    assert_binomial(int(np.count_nonzero(counts == 2)), survivors, p)


def test_decisions_of_a_message_do_not_depend_on_the_other_rates():
    _, plain = run(LinkSettings(duplicate_rate=0.3), n=5000)
    _, lossy = run(LinkSettings(duplicate_rate=0.3, drop_rate=0.5), n=5000)

    def twice(out):
        c = np.bincount([m for m, _, _ in out], minlength=5000)
        return set(np.flatnonzero(c == 2)), set(np.flatnonzero(c > 0))

    dup_plain, _ = twice(plain)
    dup_lossy, alive = twice(lossy)
    assert dup_lossy == dup_plain & alive


@pytest.mark.parametrize("r", [0.1, 0.4])
def test_reorder_swaps_neighbours_at_the_rate(r):
    core, out = run(LinkSettings(reorder_rate=r))
    order = [m for m, _, _ in out]
    assert sorted(order) == list(range(N))  # nothing lost or doubled
    held = [order[k + 1] for k in range(N - 1) if order[k + 1] < order[k]]
    # each held message i comes out right after i + 1, which was released with it
    for i in held:
        k = order.index(i)
        assert order[k - 1] == i + 1
    assert core.counts.held == len(held)
    # a message is a candidate unless its predecessor was held: held ~ Bin(N - held, r)
    assert_binomial(len(held), N - len(held), r)
    # the held one waits for the next message: one spacing longer than the others
    t_out = {m: t for m, _, t in out}
    assert all(t_out[i] == t_out[i + 1] for i in held)


def test_held_message_waits_through_an_outage_then_comes_after_the_next():
    core = LinkCore(LinkSettings(reorder_rate=1.0), seed=1)
    core.offer("a", 0)
    assert core.release(10**12) == []  # held, nothing follows
    core.configure(reorder_rate=0.0, drop_rate=1.0)
    core.offer("lost", 1)
    assert core.release(10**12) == []
    core.configure(drop_rate=0.0)
    core.offer("b", 2)
    assert core.release(2) == ["b", "a"]


def test_fixed_delay_keeps_order_and_adds_exactly_delay():
    _, out = released_exactly(LinkSettings(delay=0.05), 1000)
    assert [m for m, _ in out] == list(range(1000))
    assert all(t - m * 20_000_000 == 50_000_000 for m, t in out)


@pytest.mark.parametrize(
    "distribution, reference",
    [("uniform", stats.uniform(0.0, 0.03)), ("gaussian", stats.halfnorm(scale=0.03))],
)
def test_jitter_extra_latency_has_the_documented_distribution(distribution, reference):
    n = 5000
    settings = LinkSettings(delay=0.01, jitter=0.03, jitter_distribution=distribution)
    _, out = released_exactly(settings, n)
    extra = np.array([(t - m * 20_000_000) / NS - 0.01 for m, t in out])
    assert len(extra) == n and extra.min() >= 0.0
    assert stats.kstest(extra, reference.cdf).pvalue > 1e-3
    # order statistics: the k-th smallest of n is at the reference's k/(n+1) quantile,
    # within the Beta(k, n+1-k) spread of that quantile
    ranked = np.sort(extra)
    for k in (n // 100, n // 2, n - n // 100):
        u = k / (n + 1)
        spread = math.sqrt(u * (1 - u) / (n + 2))
        assert reference.cdf(ranked[k - 1]) == pytest.approx(u, abs=Z * spread)
    if distribution == "uniform":
        assert extra.max() <= 0.03 + 1e-9
        assert extra.min() < 0.03 * 10 / n  # P(min > 10/n of the range) ~ e^-10


def test_jitter_larger_than_spacing_reorders_and_spacing_larger_does_not():
    _, wide = released_exactly(LinkSettings(jitter=0.1), 2000)
    _, narrow = released_exactly(LinkSettings(jitter=0.019), 2000)
    assert [m for m, _ in wide] != list(range(2000))
    assert [m for m, _ in narrow] == list(range(2000))


def test_same_seed_same_link_other_seed_other_link():
    settings = LinkSettings(
        delay=0.01, jitter=0.02, drop_rate=0.2, duplicate_rate=0.1, reorder_rate=0.1
    )
    a = run(settings, n=3000, seed=11)[1]
    b = run(settings, n=3000, seed=11)[1]
    c = run(settings, n=3000, seed=12)[1]
    assert a == b
    assert a != c


def test_configure_applies_from_the_next_message():
    core = LinkCore(LinkSettings(delay=0.0), seed=0)
    core.offer("early", 0)
    core.configure(delay=1.0)
    core.offer("late", 0)
    assert core.release(0) == ["early"]
    assert core.release(NS) == ["late"]


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"drop_rate": 1.5}, "link.drop_rate"),
        ({"duplicate_rate": -0.1}, "link.duplicate_rate"),
        ({"reorder_rate": math.nan}, "link.reorder_rate"),
        ({"delay": -1.0}, "link.delay"),
        ({"jitter": math.inf}, "link.jitter"),
        ({"delay": "1"}, "link.delay"),
        ({"jitter_distribution": "pareto"}, "link.jitter_distribution"),
    ],
)
def test_invalid_settings_are_refused_with_the_field_name(changes, field):
    with pytest.raises(ConfigError, match=rf"^{field}:"):
        LinkSettings(**changes)
    core = LinkCore(LinkSettings(), seed=0)
    with pytest.raises(ConfigError, match=rf"^{field}:"):
        core.configure(**changes)
    assert core.settings == LinkSettings()
