"""Coins, credits and stages (clonemotion.game.credits) on timelines with named times: coin-up in
each coin mode, partial coins and games that survive a restart, the maximum of credits, stage
costs of long songs, event mode, the [cabinet] settings, and the power-cut test (a process
killed with SIGKILL at random moments loses no coin and makes no credit without its coins)."""

from __future__ import annotations

import sys
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from clonemotion.config import defaults, parse_config
from clonemotion.errors import ConfigError, StoreError
from clonemotion.game.credits import CoinMode, CreditRules, Credits
from clonemotion.game.store import Balance, Store
from tests.project_scripts import load

ROOT = Path(__file__).resolve().parents[1]
CET = timezone(timedelta(hours=1))
DOORS = datetime(2026, 12, 16, 18, 0, tzinfo=CET)
FIRST_COIN = DOORS + timedelta(minutes=5)
SECOND_COIN = FIRST_COIN + timedelta(seconds=4)
THIRD_COIN = SECOND_COIN + timedelta(seconds=3)
START = THIRD_COIN + timedelta(seconds=5)
SONG_1 = START + timedelta(seconds=40)
SONG_2 = SONG_1 + timedelta(minutes=3)
SONG_3 = SONG_2 + timedelta(minutes=3)
GAME_OVER = SONG_3 + timedelta(minutes=3)
RESTART = GAME_OVER + timedelta(minutes=10)

SHORT_S, LONG_S, LONGER_S = 95.0, 150.0, 300.0


def pay(**changes) -> CreditRules:
    return CreditRules(CoinMode.PAY, **changes)


@pytest.fixture
def path(tmp_path):
    return tmp_path / "cabinet.sqlite"


def cabinet(path: Path, rules: CreditRules) -> Credits:
    return Credits(Store(path), rules)


# -- coin-up in each mode --------------------------------------------------------------------

def test_pay_mode_one_coin_one_credit_three_stages(path):
    credits = cabinet(path, pay())
    assert credits.state().text == "CREDITS 0" and not credits.can_start_game()
    inserted = credits.insert_coin(FIRST_COIN)
    assert inserted.banked and inserted.state.credits == 1
    assert inserted.state.text == "CREDIT 1" and credits.can_start_game()
    game = credits.start_game(START)
    assert credits.state().credits == 0 and game.stages == 3 and credits.stages_left == 3
    for when in (SONG_1, SONG_2, SONG_3):
        assert credits.can_play(SHORT_S)
        assert credits.play_song(SHORT_S, when) == 1
    assert credits.stages_left == 0 and not credits.can_play(SHORT_S)
    credits.end_game(GAME_OVER)
    assert credits.game is None and not credits.can_start_game()


def test_pay_mode_three_coins_a_credit_shows_the_coins_towards_it(path):
    credits = cabinet(path, pay(coins_per_credit=3))
    assert credits.insert_coin(FIRST_COIN).state.text == "CREDITS 0  1/3"
    second = credits.insert_coin(SECOND_COIN).state
    assert (second.credits, second.coins, second.coins_needed) == (0, 2, 1)
    assert not credits.can_start_game()
    with pytest.raises(StoreError, match="no credit"):
        credits.start_game(SECOND_COIN)
    assert credits.game is None
    assert credits.insert_coin(THIRD_COIN).state.text == "CREDIT 1  0/3"
    assert credits.can_start_game()


def test_free_mode_plays_without_credit_and_still_counts_the_coin(path):
    credits = cabinet(path, CreditRules(CoinMode.FREE))
    assert credits.state().text == "FREE PLAY" and credits.can_start_game()
    inserted = credits.insert_coin(FIRST_COIN)
    assert not inserted.banked and inserted.state.credits == 0
    assert credits.store.coins_total() == 1  # the money is in the box
    game = credits.start_game(START)
    assert game.stages == 3 and game.mode == "free"
    assert credits.store.balance() == Balance()  # nothing taken


def test_home_mode_shows_no_credit_line_and_plays_free(path):
    credits = cabinet(path, CreditRules(CoinMode.HOME))
    assert credits.state().text == "" and credits.can_start_game()
    assert not credits.insert_coin(FIRST_COIN).banked
    credits.start_game(START)
    assert credits.stages_left == 3


def test_event_mode_unlimited_stages_but_pay_still_takes_a_credit(path):
    credits = cabinet(path, pay(event_mode=True))
    assert credits.state().text == "EVENT MODE  CREDITS 0"
    credits.insert_coin(FIRST_COIN)
    credits.start_game(START)
    assert credits.state().credits == 0 and credits.stages_left is None
    for minute in range(12):
        assert credits.play_song(LONGER_S, START + timedelta(minutes=5 * minute)) == 3
    assert credits.can_play(LONGER_S) and credits.game.songs == 12


def test_credits_held_when_the_mode_changes_are_kept_for_pay(path):
    credits = cabinet(path, pay())
    credits.insert_coin(FIRST_COIN)
    credits.rules = CreditRules(CoinMode.FREE)
    credits.insert_coin(SECOND_COIN)  # free play: counted, buys nothing
    credits.start_game(START)         # free: the held credit is not spent
    credits.end_game(GAME_OVER)
    credits.rules = pay()
    assert credits.state().credits == 1
    assert credits.store.coins_total() == 2


# -- what survives a restart -----------------------------------------------------------------

def test_partial_coins_and_credits_survive_a_reopen(path):
    credits = cabinet(path, pay(coins_per_credit=2))
    for when in (FIRST_COIN, SECOND_COIN, THIRD_COIN):
        credits.insert_coin(when)
    credits.store.close()
    again = cabinet(path, pay(coins_per_credit=2))
    state = again.state()
    assert (state.credits, state.coins) == (1, 1)
    assert again.insert_coin(RESTART).state.credits == 2  # the kept half makes a credit


def test_a_game_interrupted_by_a_restart_comes_back_with_its_stages(path):
    credits = cabinet(path, pay())
    credits.insert_coin(FIRST_COIN)
    credits.start_game(START)
    credits.play_song(LONG_S, SONG_1)  # 2 of 3 stages
    credits.store.close()
    again = cabinet(path, pay())
    assert again.game is not None and again.stages_left == 1
    assert again.can_play(SHORT_S) and not again.can_play(LONG_S)
    again.end_game(RESTART)
    again.store.close()
    assert cabinet(path, pay()).game is None


# -- the maximum of credits ------------------------------------------------------------------

def test_coins_beyond_max_credits_are_counted_but_buy_nothing(path):
    credits = cabinet(path, pay(max_credits=20))
    for second in range(20):
        assert credits.insert_coin(FIRST_COIN + timedelta(seconds=second)).banked
    extra = credits.insert_coin(SECOND_COIN + timedelta(minutes=1))
    assert not extra.banked and extra.state.credits == 20
    assert credits.store.coins_total() == 21
    assert credits.store.coins_by_day(SECOND_COIN, days=1)[0][1] == 21
    credits.start_game(START)  # below the maximum again: the next coin counts
    assert credits.insert_coin(GAME_OVER).banked and credits.state().credits == 20
    assert credits.store.integrity_check() == []


def test_a_partial_coin_waits_at_the_maximum_and_is_not_lost(path):
    credits = cabinet(path, pay(coins_per_credit=2, max_credits=20))
    for second in range(39):  # 19 credits and one coin towards the 20th
        credits.insert_coin(FIRST_COIN + timedelta(seconds=second))
    assert (credits.state().credits, credits.state().coins) == (19, 1)
    credits.service_credit(SECOND_COIN)  # the operator's credit reaches the maximum
    extra = credits.insert_coin(SECOND_COIN + timedelta(minutes=1))
    assert not extra.banked and (extra.state.credits, extra.state.coins) == (20, 1)
    credits.start_game(START)
    after = credits.insert_coin(GAME_OVER).state  # the waiting coin and this one: a credit
    assert (after.credits, after.coins) == (20, 0)
    assert credits.store.integrity_check() == []


def test_lowering_the_maximum_keeps_credits_already_held(path):
    credits = cabinet(path, pay(max_credits=30))
    for second in range(25):
        credits.insert_coin(FIRST_COIN + timedelta(seconds=second))
    credits.rules = pay(max_credits=20)
    assert credits.state().credits == 25
    assert not credits.insert_coin(SECOND_COIN + timedelta(minutes=1)).banked


def test_coins_in_count_at_a_lowered_price(path):
    credits = cabinet(path, pay(coins_per_credit=4))
    for when in (FIRST_COIN, SECOND_COIN):
        credits.insert_coin(when)
    credits.rules = pay(coins_per_credit=2)
    state = credits.state()
    assert (state.credits, state.coins) == (1, 0) and credits.can_start_game()
    credits.start_game(START)
    assert credits.store.balance() == Balance(0, 0)


def test_a_service_credit_is_kept_apart_from_coins(path):
    credits = cabinet(path, pay())
    assert credits.service_credit(FIRST_COIN).credits == 1
    assert credits.store.coins_total() == 0
    kinds = [row[0] for row in credits.store.db.execute("SELECT kind FROM ledger")]
    assert kinds == ["service"]
    assert credits.store.integrity_check() == []


# -- stage costs -----------------------------------------------------------------------------

@pytest.mark.parametrize("length_s, cost", [(30.0, 1), (149.9, 1), (150.0, 2), (299.9, 2),
                                            (300.0, 3), (600.0, 3)])
def test_stage_cost_by_length(length_s, cost):
    assert CreditRules().stage_cost(length_s) == cost


def test_a_long_song_takes_two_stages_and_the_last_stage_refuses_it(path):
    credits = cabinet(path, pay())
    credits.insert_coin(FIRST_COIN)
    credits.start_game(START)
    assert credits.play_song(LONG_S, SONG_1) == 2 and credits.stages_left == 1
    assert not credits.can_play(LONG_S) and not credits.can_play(LONGER_S)
    with pytest.raises(ValueError, match="cannot be played"):
        credits.play_song(LONG_S, SONG_2)
    assert credits.play_song(SHORT_S, SONG_2) == 1 and credits.stages_left == 0


def test_a_longer_song_takes_a_whole_game_of_three(path):
    credits = cabinet(path, CreditRules(CoinMode.FREE))
    credits.start_game(START)
    assert credits.play_song(LONGER_S, SONG_1) == 3 and credits.stages_left == 0


def test_with_one_song_per_credit_a_long_song_is_still_playable_first(path):
    credits = cabinet(path, pay(songs_per_credit=1))
    credits.insert_coin(FIRST_COIN)
    credits.start_game(START)
    assert credits.can_play(LONGER_S)
    assert credits.play_song(LONGER_S, SONG_1) == 1 and credits.stages_left == 0


def test_no_song_without_a_game(path):
    credits = cabinet(path, CreditRules(CoinMode.FREE))
    assert credits.stages_left == 0 and not credits.can_play(SHORT_S)


@given(price=st.integers(1, 16), most=st.integers(20, 100),
       moves=st.lists(st.sampled_from(["coin", "start"]), max_size=400))
def test_every_credit_is_paid_for_by_its_coins(price, most, moves):
    """With the rules fixed, whatever the order of coins and games: banked coins are exactly
    the price of the credits held and spent plus the coins towards the next; never more than
    the maximum; the coins towards a credit always fewer than its price."""
    rules = pay(coins_per_credit=price, max_credits=most)
    balance, banked, spent = Balance(), 0, 0
    for move in moves:
        if move == "coin":
            after = rules.bank_coin(balance)
            if after is not None:
                banked += 1
                balance = after
            else:
                assert balance.credits == most
        else:
            after = rules.pay_for_game(balance)
            if after is not None:
                spent += 1
                balance = after
            else:
                assert balance.credits == 0
        assert 0 <= balance.credits <= most and 0 <= balance.coins < price
        assert banked == price * (balance.credits + spent) + balance.coins


# -- the settings ----------------------------------------------------------------------------

def test_rules_from_the_default_settings_and_a_cabinet_file():
    assert CreditRules.from_config(defaults()) == CreditRules()
    config = parse_config("[cabinet]\ncoin_mode = 'pay'\ncoins_per_credit = 4\n"
                          "songs_per_credit = 5\nmax_credits = 50\nevent_mode = true\n"
                          "long_song_s = 120\nlonger_song_s = 240\n", "cabinet.toml")
    assert CreditRules.from_config(config) == CreditRules(CoinMode.PAY, 4, 5, 50, True,
                                                          120.0, 240.0)


@pytest.mark.parametrize("text, phrase", [
    ("coin_mode = 'arcade'", "must be one of"),
    ("coins_per_credit = 17", "between 1 and 16"),
    ("songs_per_credit = 0", "between 1 and 5"),
    ("max_credits = 10", "between 20 and 100"),
    ("service_pin = '12a4'", "4 to 8 digits"),
    ("service_pin = '123'", "4 to 8 digits"),
])
def test_bad_cabinet_settings_name_the_key(text, phrase):
    with pytest.raises(ConfigError, match=phrase):
        parse_config(f"[cabinet]\n{text}\n", "cabinet.toml")


def test_a_pin_and_the_database_path_are_settings():
    config = parse_config("[cabinet]\nservice_pin = '2580'\ndatabase = 'box.sqlite'\n",
                          "/srv/arcade/config.toml")
    assert config["cabinet.service_pin"] == "2580"
    assert config.path("cabinet.database") == Path("/srv/arcade/box.sqlite")


def test_the_purse_opens_the_database_the_settings_name(tmp_path):
    settings = tmp_path / "config.toml"
    settings.write_text("[cabinet]\ncoin_mode = 'pay'\ncoins_per_credit = 2\n"
                        "database = 'box.sqlite'\n")
    credits = Credits.open(parse_config(settings.read_text(), str(settings)))
    credits.insert_coin(FIRST_COIN)
    credits.close()
    assert (tmp_path / "box.sqlite").is_file()
    again = Credits.open(parse_config(settings.read_text(), str(settings)))
    assert again.state().text == "CREDITS 0  1/2"
    again.close()


def test_long_must_be_shorter_than_longer():
    config = parse_config("[cabinet]\nlong_song_s = 300\nlonger_song_s = 200\n", "c.toml")
    with pytest.raises(ConfigError, match="long_song_s.*longer_song_s"):
        CreditRules.from_config(config)


@pytest.mark.parametrize("changes", [{"coins_per_credit": 0}, {"songs_per_credit": 6},
                                     {"max_credits": 101}, {"coins_per_credit": True},
                                     {"mode": "arcade"}])
def test_rules_made_in_code_are_checked_too(changes):
    with pytest.raises(ConfigError, match="cabinet"):
        CreditRules(**changes)


# -- the power cut ---------------------------------------------------------------------------

@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL is POSIX")
def test_a_process_killed_at_random_moments_loses_no_coin(tmp_path):
    report = load("power_cut").soak(tmp_path, kills=50, seed=2026)
    assert report["problems"] == []
    assert report["kills"] == 50
    # the test proves something only if coins and games went in across the kills
    assert report["coins_returned"] >= 100 and report["games_returned"] >= 20
    assert report["coins_stored"] >= report["coins_returned"]


def test_the_power_cut_check_sees_a_lost_coin_and_a_credit_without_coins(tmp_path):
    module = load("power_cut")
    path = tmp_path / "cabinet.sqlite"
    credits = Credits(Store(path), pay(coins_per_credit=module.COINS_PER_CREDIT))
    returned = {credits.insert_coin(FIRST_COIN).coin_id for _ in range(2)}
    credits.store.db.execute("INSERT INTO ledger (t_s, kind, credits_delta, coins_delta, "
                             "credits, coins) VALUES (0, 'service', 1, 0, 2, 0)")
    credits.store.close()
    report = module.check(path, returned | {999}, set())
    assert any("999" in problem for problem in report["problems"])
    assert any("banked coins but the credits account for" in problem
               for problem in report["problems"])
