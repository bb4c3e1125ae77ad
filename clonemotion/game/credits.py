"""Coins, credits and stages: the cabinet's rules (:class:`CreditRules`, pure) and its purse
(:class:`Credits`, which writes every change to the :class:`~clonemotion.game.store.Store`
before it answers, so what the screen shows is on disk).

The rules follow StepMania's (see ``NOTES.md``):

- **Coin modes.** ``pay``: a credit starts a game, ``coins_per_credit`` coins make a credit.
  ``free``: start plays, the screen says FREE PLAY. ``home``: start plays and no credit line
  is shown at all. A coin is counted in the bookkeeping in every mode; only ``pay`` turns it
  into credit (a coin in free play buys nothing, and credit does not pile up to be given away
  when the operator switches to pay). Credits held when the mode changes are kept for when
  it is ``pay`` again.
- **Coins beyond the maximum.** At ``max_credits`` a coin is still counted in the bookkeeping
  (the money is in the box) but buys nothing and is not added to the coins towards the next
  credit. Lowering the maximum never takes away credits already held.
- **Partial coins** (1 of 2) are kept on disk like credits and survive a restart. When the
  operator lowers ``coins_per_credit``, coins already in count at the new price.
- **Stages.** A game gives ``songs_per_credit`` stages; a song of at least ``long_song_s``
  costs 2, of at least ``longer_song_s`` 3. A song costing more stages than are left cannot
  be chosen, except as the first song of a game: a credit always buys one song, so a long
  song is never unplayable when songs per credit is 1 (StepMania hides it). ``event_mode``
  gives unlimited stages (``pay`` still takes a credit to start).
- **A game survives a restart.** A power cut during a game leaves it open in the store;
  :attr:`Credits.game` gives it back with its stages, and the host decides to resume or end it.

Times are arguments: ``now`` is a timezone-aware datetime, as for the store.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from clonemotion.errors import ConfigError
from clonemotion.game.store import Balance, CoinRecord, GameRecord, Store


class CoinMode(enum.Enum):
    HOME = "home"
    FREE = "free"
    PAY = "pay"


_LIMITS = {"coins_per_credit": (1, 16), "songs_per_credit": (1, 5), "max_credits": (20, 100)}


@dataclass(frozen=True)
class CreditRules:
    """The ``[cabinet]`` settings that decide what a coin buys and what a song costs."""

    mode: CoinMode = CoinMode.HOME
    coins_per_credit: int = 1
    songs_per_credit: int = 3
    max_credits: int = 20
    event_mode: bool = False
    long_song_s: float = 150.0
    longer_song_s: float = 300.0

    def __post_init__(self) -> None:
        if not isinstance(self.mode, CoinMode):
            try:
                object.__setattr__(self, "mode", CoinMode(self.mode))
            except ValueError:
                raise ConfigError(f"cabinet.coin_mode = {self.mode!r} must be one of "
                                  "home, free, pay") from None
        for key, (low, high) in _LIMITS.items():
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(f"cabinet.{key} = {value!r} must be a whole number from "
                                  f"{low} to {high}")
        if not 0.0 < self.long_song_s < self.longer_song_s:
            raise ConfigError(f"cabinet.long_song_s = {self.long_song_s} must be above 0 and "
                              f"below cabinet.longer_song_s = {self.longer_song_s} (a longer "
                              "song costs 3 stages, a long one 2)")

    @classmethod
    def from_config(cls, config: Any) -> CreditRules:
        return cls(CoinMode(config["cabinet.coin_mode"]), config["cabinet.coins_per_credit"],
                   config["cabinet.songs_per_credit"], config["cabinet.max_credits"],
                   config["cabinet.event_mode"], config["cabinet.long_song_s"],
                   config["cabinet.longer_song_s"])

    @property
    def free(self) -> bool:
        """Whether a game starts without a credit."""
        return self.mode is not CoinMode.PAY

    @property
    def stages_per_game(self) -> int | None:
        """Stages a game gives; None is unlimited (event mode)."""
        return None if self.event_mode else self.songs_per_credit

    def stage_cost(self, song_length_s: float) -> int:
        """Stages a song of this length takes: 1, 2 (long) or 3 (longer)."""
        if song_length_s >= self.longer_song_s:
            return 3
        return 2 if song_length_s >= self.long_song_s else 1

    def settled(self, balance: Balance) -> Balance:
        """The balance with whole credits made of the coins towards them, as far as the
        maximum allows (coins already in count at the price now in force)."""
        if self.mode is not CoinMode.PAY:
            return balance
        credits, coins = balance.credits, balance.coins
        made = min(coins // self.coins_per_credit, max(0, self.max_credits - credits))
        return Balance(credits + made, coins - made * self.coins_per_credit)

    def bank_coin(self, balance: Balance) -> Balance | None:
        """The balance after one more coin, or None when the coin buys nothing (not pay mode,
        or credits at the maximum)."""
        if self.mode is not CoinMode.PAY:
            return None
        held = self.settled(balance)
        if held.credits >= self.max_credits:
            return None
        return self.settled(Balance(held.credits, held.coins + 1))

    def pay_for_game(self, balance: Balance) -> Balance | None:
        """The balance after a game's credit is taken, or None when there is none."""
        held = self.settled(balance)
        if held.credits < 1:
            return None
        return Balance(held.credits - 1, held.coins)

    def give_credit(self, balance: Balance) -> Balance | None:
        """The balance after a service credit, or None at the maximum."""
        held = self.settled(balance)
        if held.credits >= self.max_credits:
            return None
        return Balance(held.credits + 1, held.coins)


@dataclass(frozen=True)
class CreditState:
    """What the credit line shows."""

    mode: CoinMode
    credits: int
    coins: int
    coins_per_credit: int
    event_mode: bool

    @property
    def coins_needed(self) -> int:
        """Coins still to insert for the next credit (pay mode; 0 otherwise)."""
        return self.coins_per_credit - self.coins if self.mode is CoinMode.PAY else 0

    @property
    def text(self) -> str:
        """The credit line: '' at home, 'FREE PLAY', or 'CREDITS 2  1/3' (coins towards the
        next credit shown when a credit takes more than one coin)."""
        if self.mode is CoinMode.HOME:
            return ""
        event = "EVENT MODE  " if self.event_mode else ""
        if self.mode is CoinMode.FREE:
            return f"{event}FREE PLAY"
        word = "CREDIT" if self.credits == 1 else "CREDITS"
        partial = f"  {self.coins}/{self.coins_per_credit}" if self.coins_per_credit > 1 else ""
        return f"{event}{word} {self.credits}{partial}"


@dataclass(frozen=True)
class CoinInserted:
    """What a coin did: ``banked`` False when it bought nothing (free play, maximum)."""

    coin_id: int
    banked: bool
    state: CreditState


class Credits:
    """The cabinet's purse and the game in progress, over a :class:`Store`.

    Every method that changes something has written it (one transaction) before it returns.
    """

    def __init__(self, store: Store, rules: CreditRules) -> None:
        self.store = store
        self._rules = rules
        self._game = store.open_game()

    @classmethod
    def open(cls, config: Any) -> Credits:
        """The cabinet's purse as the settings say: ``cabinet.database`` (relative to the
        settings file) and the ``[cabinet]`` rules."""
        rules = CreditRules.from_config(config)
        return cls(Store(config.path("cabinet.database")), rules)

    def close(self) -> None:
        self.store.close()

    @property
    def rules(self) -> CreditRules:
        return self._rules

    @rules.setter
    def rules(self, rules: CreditRules) -> None:
        """New settings from the operator menu: they apply to the next coin and the next game
        (a game going on keeps the stages it started with)."""
        self._rules = rules

    # -- money -------------------------------------------------------------------------------

    def state(self) -> CreditState:
        held = self._rules.settled(self.store.balance())
        return CreditState(self._rules.mode, held.credits, held.coins,
                           self._rules.coins_per_credit, self._rules.event_mode)

    def insert_coin(self, now: datetime, *, source: str = "coin") -> CoinInserted:
        """A coin went in (after the coin switch's debounce). It is on disk when this returns."""
        record: CoinRecord = self.store.record_coin(now, self._rules.bank_coin, source=source)
        return CoinInserted(record.coin_id, record.banked, self.state())

    def service_credit(self, now: datetime) -> CreditState:
        """A credit the operator gives (pay mode), kept apart from coins in the ledger."""
        if self._rules.mode is CoinMode.PAY:
            self.store.record_service_credit(now, self._rules.give_credit)
        return self.state()

    # -- games -------------------------------------------------------------------------------

    @property
    def game(self) -> GameRecord | None:
        """The game going on, or None (also one a restart interrupted)."""
        return self._game

    def can_start_game(self) -> bool:
        return self._rules.free or self.state().credits >= 1

    def start_game(self, now: datetime) -> GameRecord:
        """Begin a game: takes a credit in pay mode, nothing otherwise; gives
        ``songs_per_credit`` stages (unlimited in event mode). A game still open is ended.
        Raises :class:`~clonemotion.errors.StoreError` in pay mode without a credit (check
        :meth:`can_start_game` first)."""
        pay = None if self._rules.free else self._rules.pay_for_game
        self._game = self.store.start_game(now, mode=self._rules.mode.value,
                                           stages=self._rules.stages_per_game, pay=pay)
        return self._game

    @property
    def stages_left(self) -> int | None:
        """Stages left in the game (None: unlimited; 0 when no game goes on)."""
        return 0 if self._game is None else self._game.stages_left

    def stage_cost(self, song_length_s: float) -> int:
        return self._rules.stage_cost(song_length_s)

    def can_play(self, song_length_s: float) -> bool:
        """Whether the game can take this song now (the wheel greys out the others)."""
        if self._game is None:
            return False
        left = self._game.stages_left
        if left is None:
            return True
        if left <= 0:
            return False
        return self.stage_cost(song_length_s) <= left or self._game.songs == 0

    def play_song(self, song_length_s: float, now: datetime) -> int:
        """Charge the song's stages as it starts (a song left half-way is still paid);
        returns the stages charged (the first song of a game never takes more than the game
        has). Raises ValueError when :meth:`can_play` says no."""
        if not self.can_play(song_length_s):
            raise ValueError(f"a {song_length_s:.0f} s song cannot be played now "
                             f"({self.stages_left} stages left)")
        cost = self.stage_cost(song_length_s)
        left = self._game.stages_left
        if left is not None:
            cost = min(cost, left)
        self._game = self.store.charge_stages(self._game.game_id, cost, now)
        return cost

    def end_game(self, now: datetime) -> None:
        """The player is done (stages used up, or they walked away)."""
        if self._game is not None:
            self.store.end_game(self._game.game_id, now)
            self._game = None
