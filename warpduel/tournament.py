"""Round-robin results → win/draw/loss matrix and Elo ratings with bootstrap confidence intervals.

Elo here is the maximum-likelihood Bradley–Terry fit on the Elo scale (a draw counts half a win
for each side), anchored so the ratings average 1500; intervals come from resampling the bouts of
every pairing. This is the usual way to rate a fixed pool of agents (as opposed to the online
K-factor update, whose result depends on the order of the games).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from warpduel.bout import BoutResult, RunResult


ELO_SCALE = 400.0 / np.log(10.0)


@dataclass
class Table:
    names: list[str]
    wins: np.ndarray  # (n, n): wins[i, j] = bouts i won against j
    draws: np.ndarray  # symmetric

    @classmethod
    def empty(cls, names: list[str]) -> Table:
        n = len(names)
        return cls(list(names), np.zeros((n, n), np.int64), np.zeros((n, n), np.int64))

    def add(self, i: int, j: int, wins_i: int, wins_j: int, draws: int) -> None:
        self.wins[i, j] += wins_i
        self.wins[j, i] += wins_j
        self.draws[i, j] += draws
        self.draws[j, i] += draws

    @property
    def losses(self) -> np.ndarray:
        return self.wins.T

    def games(self) -> np.ndarray:
        return self.wins + self.wins.T + self.draws

    def as_dict(self) -> dict:
        return {"names": self.names, "wins": self.wins.tolist(), "draws": self.draws.tolist(),
                "losses": self.losses.tolist()}


def fit_elo(wins: np.ndarray, draws: np.ndarray, iters: int = 2000, prior_games: float = 0.5) -> np.ndarray:
    """ML ratings (Elo points, mean 1500). ``prior_games``: a half-draw against a virtual 1500
    player for every agent, which keeps ratings finite for unbeaten (or winless) agents."""
    n = wins.shape[0]
    score = wins + 0.5 * draws  # points i took from j
    games = score + score.T
    total_score = score.sum(1) + 0.5 * prior_games
    r = np.zeros(n)
    for _ in range(iters):  # minorisation-maximisation (Hunter 2004) on strengths exp(r)
        s = np.exp(r)
        denom = (games / (s[:, None] + s[None, :])).sum(1) + prior_games / (s + 1.0)
        new = np.log(np.maximum(total_score, 1e-12) / np.maximum(denom, 1e-12))
        new -= new.mean()
        if np.max(np.abs(new - r)) < 1e-10:
            r = new
            break
        r = new
    return 1500.0 + ELO_SCALE * r


# below this many bouts an agent's interval is shown as coming from few bouts (warpduel eval)
FEW_BOUTS = 10


def elo_with_intervals(table: Table, samples: int = 200, seed: int = 0, level: float = 0.95):
    """(elo, low, high) arrays. Each resample draws every pairing's bouts from outcome rates drawn
    from a Dirichlet over its counts plus ½ (Jeffreys): a plain resample of 2 draws is 2 draws every
    time, a zero-width "95 %" interval from no evidence; this one is as wide as 2 bouts are uncertain."""
    rng = np.random.default_rng(seed)
    elo = fit_elo(table.wins, table.draws)
    n = len(table.names)
    boot = np.empty((samples, n))
    for b in range(samples):
        w = np.zeros_like(table.wins)
        d = np.zeros_like(table.draws)
        for i in range(n):
            for j in range(i + 1, n):
                g = int(table.wins[i, j] + table.wins[j, i] + table.draws[i, j])
                if g == 0:
                    continue
                p = rng.dirichlet(np.array([table.wins[i, j], table.wins[j, i], table.draws[i, j]], float) + 0.5)
                wi, wj, dd = rng.multinomial(g, p)
                w[i, j], w[j, i], d[i, j], d[j, i] = wi, wj, dd, dd
        boot[b] = fit_elo(w, d)
    alpha = (1.0 - level) / 2
    low, high = np.quantile(boot, alpha, axis=0), np.quantile(boot, 1 - alpha, axis=0)
    # After a lopsided record (10 wins of 10) the prior's half bout of each outcome pulls every
    # resample towards the middle, past the fit of the record itself: an interval that left out the
    # rating printed beside it would read as a mistake, so it is widened to reach it.
    return elo, np.minimum(low, elo), np.maximum(high, elo)


def plot_table(table: Table, elo, low, high, out: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpduel.plot import save_figure

    n = len(table.names)
    games = np.maximum(table.games(), 1)
    # pairings that played no bout (the diagonal) are grey, not the colour of a score of 0
    rate = np.where(table.games() > 0, (table.wins + 0.5 * table.draws) / games, np.nan)
    cmap = plt.get_cmap("RdBu").with_extremes(bad="0.85")
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(5 + 1.1 * n, 0.6 * n + 3), gridspec_kw={"width_ratios": [3, 2]})
    im = ax0.imshow(rate, vmin=0, vmax=1, cmap=cmap)
    for i in range(n):
        for j in range(n):
            if i != j and table.games()[i, j]:
                ax0.text(j, i, f"{table.wins[i, j]}/{table.draws[i, j]}/{table.losses[i, j]}", ha="center",
                         va="center", fontsize=7)
    ax0.set_xticks(range(n), table.names, rotation=45, ha="right")
    ax0.set_yticks(range(n), table.names)
    ax0.set_title("row vs column: W/D/L (colour = score)")
    fig.colorbar(im, ax=ax0, fraction=0.046)
    order = np.argsort(elo)
    ax1.errorbar(elo[order], range(n), xerr=[elo[order] - low[order], high[order] - elo[order]], fmt="o", capsize=3)
    ax1.set_yticks(range(n), [table.names[k] for k in order])
    ax1.set_xlabel("Elo (95% CI)")
    ax1.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out)


# ---- round robins of bouts (warpduel.bout plays them; these pair the players and tally the results)
def round_robin_pairs(n_players: int, bouts: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Every unordered pairing i < j, ``bouts`` worlds each: the first half i red, the rest j red.

    Returns (pairs per world as (red, blue), the (i, j) pairing of each world)."""
    pairs, pairing = [], []
    for i in range(n_players):
        for j in range(i + 1, n_players):
            for b in range(bouts):
                pairs.append((i, j) if b < (bouts + 1) // 2 else (j, i))
                pairing.append((i, j))
    return pairs, pairing


# what decided a bout, most decisive first (a bout's end can carry several reasons)
DECIDERS = ("touch", "rear_limit", "draw", "fall", "out_of_arena", "stuck", "too_close", "time", "diverged")


def decided_by(bouts: list[BoutResult]) -> dict[str, dict[str, int]]:
    """{deciding reason: {winner: count}} over ``bouts``: how each result came about."""
    from warpduel.bout import SIDES  # (here, not above: the ratings need no simulator)

    out: dict[str, dict[str, int]] = {}
    for b in bouts:
        why = next((r for r in DECIDERS if r in b.reasons), "unfinished")
        kind = "win" if b.winner in SIDES else b.winner
        out.setdefault(why, {}).setdefault(kind, 0)
        out[why][kind] += 1
    return out


def tournament_table(names: list[str], run: RunResult, pairs, pairing):
    """W/D/L table of a round robin; a bout with no result counts as a draw."""
    from warpduel.bout import SIDES

    table = Table.empty(names)
    for b, (red, blue), (i, j) in zip(run.bouts, pairs, pairing):
        if b.winner in SIDES:
            won = red if b.winner == "red" else blue
            table.add(i, j, int(won == i), int(won == j), 0)
        else:
            table.add(i, j, 0, 0, 1)
    return table
