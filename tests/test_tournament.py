"""Elo fit and the results table (the bouts themselves are exercised by the fight tests)."""

from __future__ import annotations

import numpy as np

from warpduel.tournament import Table, elo_with_intervals, fit_elo, plot_table


def test_table_is_consistent():
    t = Table.empty(["a", "b", "c"])
    t.add(0, 1, wins_i=7, wins_j=2, draws=1)
    t.add(1, 2, wins_i=3, wins_j=3, draws=4)
    assert t.wins[0, 1] == t.losses[1, 0] == 7 and t.wins[1, 0] == t.losses[0, 1] == 2
    assert (t.draws == t.draws.T).all() and t.games()[0, 1] == 10


def test_elo_recovers_known_strengths():
    rng = np.random.default_rng(0)
    true = np.array([1300.0, 1500.0, 1700.0])
    t = Table.empty(["weak", "mid", "strong"])
    for i in range(3):
        for j in range(i + 1, 3):
            p = 1 / (1 + 10 ** ((true[j] - true[i]) / 400))
            wins = rng.binomial(2000, p)
            t.add(i, j, wins_i=wins, wins_j=2000 - wins, draws=0)
    elo = fit_elo(t.wins, t.draws, prior_games=0.0)
    np.testing.assert_allclose(elo - elo.mean(), true - true.mean(), atol=25)


def test_even_results_equal_ratings_and_intervals_cover(tmp_path):
    t = Table.empty(["x", "y"])
    t.add(0, 1, wins_i=10, wins_j=10, draws=5)
    elo, lo, hi = elo_with_intervals(t, samples=50)
    assert abs(elo[0] - elo[1]) < 1e-6 and (lo <= elo).all() and (elo <= hi).all()
    out = plot_table(t, elo, lo, hi, tmp_path / "t.png", "test")
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_two_bouts_give_an_interval_as_wide_as_two_bouts_are_uncertain():
    # every resample of 2 draws is 2 draws: a plain bootstrap's "95 %" interval had zero width
    t = Table.empty(["x", "y"])
    t.add(0, 1, wins_i=0, wins_j=0, draws=2)
    elo, lo, hi = elo_with_intervals(t, samples=200)
    assert (hi - lo).min() > 100
    # many bouts of the same results: narrow again
    t = Table.empty(["x", "y"])
    t.add(0, 1, wins_i=0, wins_j=0, draws=400)
    _, lo, hi = elo_with_intervals(t, samples=200)
    assert (hi - lo).max() < 60


def test_a_lopsided_record_is_inside_its_own_interval():
    # a boxing round robin (warpduel eval, 10 bouts a pairing): one baseline lost all its bouts, the
    # rest mostly drew. The resamples' prior pulls the lopsided records towards the middle, past the
    # fitted ratings (1737 printed beside 1580–1720); the interval printed beside a rating must hold it
    names = ["a", "b", "c", "d", "random", "imitation"]
    t = Table.empty(names)
    for i, j, wi, wj, d in [(0, 1, 0, 0, 10), (0, 2, 4, 0, 6), (0, 3, 1, 1, 8), (0, 5, 0, 0, 10),
                            (1, 2, 10, 0, 0), (1, 3, 1, 0, 9), (1, 5, 0, 0, 10), (2, 3, 1, 4, 5),
                            (2, 5, 0, 1, 9), (3, 5, 0, 1, 9)] + [(k, 4, 10, 0, 0) for k in (0, 1, 2, 3, 5)]:
        t.add(i, j, wins_i=wi, wins_j=wj, draws=d)
    elo, lo, hi = elo_with_intervals(t, samples=200, seed=777)
    assert (lo <= elo).all() and (elo <= hi).all(), (lo, elo, hi)
    assert elo[names.index("random")] == elo.min()
