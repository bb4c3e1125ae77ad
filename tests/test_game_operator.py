"""The operator menu (clonemotion.game.operator), driven with the cabinet's buttons only, on a
real song library, a real settings file (a copy of the project's config.toml) and a real store:
what the operator does reaches the files and the cabinet, and every mistake is a message."""

from __future__ import annotations

import shutil
import tomllib
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from clonemotion.config import SETTINGS, defaults, load_config
from clonemotion.game.cabinet import Cabinet, Purse
from clonemotion.game.credits import CoinMode, CreditRules, Credits
from clonemotion.game.machine import Action, Machine
from clonemotion.game.operator import (
    OFFSET_RANGE_MS,
    SYNC_COUNT_IN,
    SYNC_SAMPLES,
    Operator,
    sync_offset,
)
from clonemotion.game.states import FLOW
from clonemotion.game.store import Store
from clonemotion.songs import SongList
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import SourceStatus, StatusEvent
from tests.songs_fixtures import make_song

ROOT_CONFIG = Path(__file__).resolve().parents[1] / "config.toml"
EVENING = datetime(2026, 12, 16, 21, 0, tzinfo=UTC)


@pytest.fixture()
def cabinet(tmp_path):
    """A cabinet with three songs (the third disabled), its settings file and its store."""
    library = tmp_path / "songs"
    library.mkdir()
    songs = SongList.load(library)
    for song_id in ("alpha", "bravo", "charlie"):
        make_song(library, song_id, toml=_titled(song_id))
        songs.add(song_id, enabled=song_id != "charlie")
    songs.save()
    (library / "songlist.toml").write_text("# the venue's own note\n"
                                           + (library / "songlist.toml").read_text())
    settings = tmp_path / "config.toml"
    shutil.copy(ROOT_CONFIG, settings)
    config = load_config(settings)
    store = Store(tmp_path / "cabinet.sqlite")
    purse = Purse(Credits(store, CreditRules.from_config(config)), epoch=EVENING)
    cab = Cabinet(config, library, [], purse)
    cab.reload_songs()
    yield cab
    store.close()


def _titled(song_id: str) -> str:
    from tests.songs_fixtures import SONG_TOML

    return SONG_TOML.replace('title = "Test Song"', f'title = "{song_id.title()} Song"')


class Driver:
    """Presses the cabinet's buttons, a tenth of a second apart."""

    def __init__(self, cab: Cabinet, operator: Operator | None = None, t_s: float = 100.0):
        self.cab = cab
        self.op = operator or Operator(diagnose=lambda config: ["USB: a fake tracker"])
        self.t_s = t_s
        self.outcomes: list[str] = []
        self.op.enter(cab, self.t_s)

    def press(self, *actions: Action) -> str | None:
        outcome = None
        for action in actions:
            self.t_s += 0.1
            outcome = self.op.action(self.cab, action, self.t_s)
            if outcome:
                self.outcomes.append(outcome)
        return outcome

    @property
    def view(self) -> dict:
        return self.op.view(self.cab, self.t_s)

    def labels(self) -> list[str]:
        return [item["label"] for item in self.view["items"]]

    def choose(self, label: str) -> str | None:
        """Move to the item whose label starts with ``label`` with RIGHT, choose it with
        START (three buttons are enough)."""
        labels = self.labels()
        target = next(k for k, text in enumerate(labels) if text.startswith(label))
        steps = (target - self.view["cursor"]) % len(labels)
        return self.press(*[Action.RIGHT] * steps, Action.START)

    def pick(self, value: str) -> str | None:
        """On a choice or confirmation, move to ``value`` and choose it."""
        options = self.view["options"]
        target = next(k for k, text in enumerate(options) if text.startswith(value))
        steps = (target - self.view["index"]) % len(options)
        return self.press(*[Action.RIGHT] * steps, Action.START)


def settings_text(cab: Cabinet) -> str:
    return Path(cab.config.source).read_text()


# -- the menu and the machine -------------------------------------------------------------------

def test_the_root_menu_lists_the_operators_tasks_and_ends_with_leave(cabinet):
    menu = Driver(cabinet)
    assert menu.view["page"] == "menu"
    assert menu.labels() == ["Songs", "Coins and credits", "Judge strictness", "Tracker",
                             "Sync calibration", "Bookkeeping", "Clear bookkeeping",
                             "Reset settings", "Leave the operator menu"]
    assert menu.view["footer"] == f"settings: {cabinet.config.source}"
    assert menu.press(Action.LEFT) is None  # wraps round to the last item
    assert menu.view["cursor"] == 8
    assert menu.press(Action.SELECT) == "leave"


def test_back_goes_up_and_leaves_from_the_first_page(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    assert menu.view["title"] == "Songs"
    assert menu.press(Action.BACK) is None
    assert menu.view["title"] == "Operator menu"
    assert menu.press(Action.BACK) == "leave"


def test_service_and_test_move_and_choose_like_a_coin_door(cabinet):
    menu = Driver(cabinet)
    menu.press(Action.SERVICE, Action.TEST)
    assert menu.view["title"] == "Coins and credits"


class Idle:
    def __init__(self, name):
        self.name = name

    def enter(self, cabinet, now_s):
        pass

    def action(self, cabinet, action, now_s):
        return None

    def tick(self, cabinet, now_s):
        return None

    def view(self, cabinet, now_s):
        return {}


def test_the_service_key_opens_the_menu_from_any_state_and_leaving_goes_to_attract(cabinet):
    machine = Machine(cabinet, {"attract": lambda: Idle("attract"), "select": lambda: Idle(
        "select"), "operator": Operator}, FLOW, start="select")
    machine.begin(0.0)
    machine.action(Action.SERVICE, 1.0)
    assert machine.state.name == "operator"
    machine.action(Action.SERVICE, 1.1)  # in the menu, service moves the cursor
    assert machine.view(1.1)["cursor"] == 1
    machine.action(Action.LEFT, 1.2)
    machine.action(Action.LEFT, 1.3)
    machine.action(Action.SELECT, 1.4)
    assert [(t.origin, t.outcome, t.target) for t in machine.transitions] == [
        ("select", "service", "operator"), ("operator", "leave", "attract")]


def test_an_operator_who_walks_away_is_taken_back_to_attract(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    assert menu.op.tick(cabinet, menu.t_s + 599.0) is None
    assert menu.op.tick(cabinet, menu.t_s + 600.5) == "leave"


def test_a_coin_while_the_menu_is_open_is_counted(cabinet):
    menu = Driver(cabinet)
    menu.press(Action.COIN)
    assert cabinet.credits.store.coins_total() == 1
    assert menu.view["message"].startswith("coin counted")


# -- the PIN ------------------------------------------------------------------------------------

def with_pin(cabinet, pin: str) -> None:
    cabinet.config = load_config(_write(cabinet, "service_pin = \"\"", f'service_pin = "{pin}"'))


def _write(cabinet, old: str, new: str) -> Path:
    path = Path(cabinet.config.source)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


def enter_pin(menu: Driver, digits: str) -> str | None:
    outcome = None
    for digit in digits:
        outcome = menu.press(*[Action.RIGHT] * int(digit), Action.SELECT)
    return outcome


def test_the_right_pin_opens_the_menu(cabinet):
    with_pin(cabinet, "2580")
    menu = Driver(cabinet)
    assert menu.view == {"page": "pin", "title": "Operator PIN", "length": 4, "entered": 0,
                         "digit": 0, "message": ""}
    assert enter_pin(menu, "258") is None
    assert menu.view["entered"] == 3
    assert enter_pin(menu, "0") is None
    assert menu.view["page"] == "menu"


def test_a_wrong_pin_leaves(cabinet):
    with_pin(cabinet, "2580")
    menu = Driver(cabinet)
    assert enter_pin(menu, "2581") == "leave"
    assert cabinet.messages[-1] == "wrong PIN"


def test_back_takes_a_pin_digit_back_and_then_leaves(cabinet):
    with_pin(cabinet, "1234")
    menu = Driver(cabinet)
    enter_pin(menu, "19")  # the 9 was a slip
    menu.press(Action.BACK)
    assert menu.view["entered"] == 1 and menu.view["digit"] == 9
    menu.press(*[Action.RIGHT] * 3)  # 9 -> 0 -> 1 -> 2
    assert enter_pin(menu, "034") is None  # the 2 is taken with its SELECT, then 3, 4
    assert menu.view["page"] == "menu"
    again = Driver(cabinet)
    assert again.press(Action.BACK) == "leave"


def test_an_unanswered_pin_times_out(cabinet):
    with_pin(cabinet, "1234")
    menu = Driver(cabinet)
    assert menu.op.tick(cabinet, menu.t_s + 29.0) is None
    assert menu.op.tick(cabinet, menu.t_s + 31.0) == "leave"


# -- songs --------------------------------------------------------------------------------------

def test_the_song_list_shows_every_song_with_whether_it_is_offered(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    items = menu.view["items"]
    assert [(i["label"], i["value"]) for i in items[:3]] == [
        ("1. Alpha Song", "on"), ("2. Bravo Song", "on"), ("3. Charlie Song", "off")]
    assert [i["label"] for i in items[3:]] == ["Reload songs", "Check songs", "Import a song",
                                                "Back"]


def test_offering_a_song_writes_the_list_keeping_its_comments_and_reloads(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("3.")
    menu.choose("Offered")
    assert [s.id for s in cabinet.songs] == ["alpha", "bravo", "charlie"]
    text = (cabinet.songs_folder / "songlist.toml").read_text()
    assert text.startswith("# the venue's own note\n")
    assert SongList.load(cabinet.songs_folder).ids(enabled_only=True) == ["alpha", "bravo",
                                                                           "charlie"]
    assert menu.view["message"] == "charlie offered; 3 songs offered"
    menu.choose("Offered")
    assert [s.id for s in cabinet.songs] == ["alpha", "bravo"]


def test_moving_songs_up_and_down(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("2.")
    menu.choose("Move up")
    assert SongList.load(cabinet.songs_folder).ids() == ["bravo", "alpha", "charlie"]
    assert [s.id for s in cabinet.songs] == ["bravo", "alpha"]
    menu.choose("Move up")
    assert menu.view["message"] == "bravo is already first"
    menu.choose("Move down")
    menu.choose("Move down")
    assert SongList.load(cabinet.songs_folder).ids() == ["alpha", "charlie", "bravo"]
    menu.press(Action.BACK)
    assert menu.labels()[:3] == ["1. Alpha Song", "2. Charlie Song", "3. Bravo Song"]


def test_removing_a_song_asks_first_and_no_keeps_it(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("1.")
    menu.choose("Remove")
    assert menu.view["page"] == "confirm" and menu.view["index"] == 0  # starts on No
    menu.press(Action.START)
    assert (cabinet.songs_folder / "alpha").is_dir()
    assert menu.view["title"] == "Alpha Song"  # the song's page, under its title
    menu.choose("Remove")
    menu.pick("Yes")
    assert not (cabinet.songs_folder / "alpha").exists()
    assert SongList.load(cabinet.songs_folder).ids() == ["bravo", "charlie"]
    assert [s.id for s in cabinet.songs] == ["bravo"]
    assert menu.view["title"] == "Songs"  # back on the list, the removed song's page closed


def test_a_broken_song_is_a_message_when_reloading(cabinet):
    (cabinet.songs_folder / "bravo" / "motion.bvh").write_text("HIERARCHY\nROOT")
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("Reload songs")
    assert "bravo" in menu.view["message"] and "motion.bvh" in menu.view["message"]
    assert menu.view["title"] == "Songs"
    assert [i["value"] for i in menu.view["items"][:3]] == ["on", "not offered: broken", "off"]
    menu.choose("Check songs")
    assert menu.view["page"] == "lines"
    assert menu.view["lines"][0] == "3 songs, 1 with a problem"
    assert menu.view["lines"][1] == "alpha: ok"
    assert menu.view["lines"][2].startswith("bravo: ")


def test_a_song_list_edited_into_nonsense_is_a_message(cabinet):
    (cabinet.songs_folder / "songlist.toml").write_text("[[song]]\nid = 3\n")
    menu = Driver(cabinet)
    menu.choose("Songs")
    assert "id must be a song id" in menu.view["notice"]
    assert menu.labels() == ["Back"]
    assert cabinet.messages == []  # a notice on the page, not a message each frame


# -- import -------------------------------------------------------------------------------------

def use_stick(cabinet, stick: Path) -> None:
    cabinet.config = load_config(_write(cabinet, 'import_folder = ""',
                                        f'import_folder = "{stick}"'))


def test_importing_a_song_from_the_stick(cabinet, tmp_path):
    stick = tmp_path / "stick"
    make_song(stick / "dances", "delta", toml=_titled("delta"))
    make_song(stick, "alpha")  # already in the library
    use_stick(cabinet, stick)
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("Import")
    assert [(i["label"], i["value"]) for i in menu.view["items"]] == [
        (str(stick / "alpha"), "in the library"), (str(stick / "dances" / "delta"), ""),
        ("Back", "")]
    menu.choose(str(stick / "dances"))
    assert menu.view["message"] == "imported Delta Song (delta); 3 songs offered"
    assert (cabinet.songs_folder / "delta" / "song.toml").is_file()
    assert [s.id for s in cabinet.songs] == ["alpha", "bravo", "delta"]
    menu.choose(str(stick / "alpha"))
    assert "already in the library" in menu.view["message"]


def test_a_song_that_does_not_load_is_refused_and_the_library_is_untouched(cabinet, tmp_path):
    stick = tmp_path / "stick"
    (make_song(stick, "echo") / "music.wav").write_bytes(b"not audio")
    use_stick(cabinet, stick)
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("Import")
    menu.choose(str(stick / "echo"))
    assert str(stick / "echo") in menu.view["message"]
    assert not (cabinet.songs_folder / "echo").exists()
    assert SongList.load(cabinet.songs_folder).ids() == ["alpha", "bravo", "charlie"]


def test_no_stick_says_where_it_looked(cabinet, tmp_path):
    use_stick(cabinet, tmp_path / "empty")
    menu = Driver(cabinet)
    menu.choose("Songs")
    menu.choose("Import")
    assert menu.view["page"] == "lines"
    assert menu.view["lines"][0] == f"No song folders found in {tmp_path / 'empty'}."
    menu.press(Action.START)
    assert menu.view["title"] == "Songs"


# -- settings -----------------------------------------------------------------------------------

def test_coin_mode_is_saved_with_the_files_comments_and_reaches_the_credits(cabinet):
    before = settings_text(cabinet)
    menu = Driver(cabinet)
    menu.choose("Coins")
    assert menu.view["items"][0] == {"label": "Coin mode", "value": "home"}
    menu.choose("Coin mode")
    assert menu.view["page"] == "choice" and menu.view["value"] == "home"
    menu.pick("pay")
    after = settings_text(cabinet)
    assert after == before.replace('coin_mode = "home"', 'coin_mode = "pay"')
    assert cabinet.config["cabinet.coin_mode"] == "pay"
    assert cabinet.credits.credits.rules.mode is CoinMode.PAY
    assert menu.view["items"][0]["value"] == "pay"
    assert menu.view["message"] == "Coin mode: pay (saved)"


def test_confirming_the_value_it_had_changes_nothing(cabinet):
    path = Path(cabinet.config.source)
    stamp = path.stat().st_mtime_ns
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Songs per credit")
    menu.press(Action.RIGHT, Action.LEFT, Action.SELECT)
    assert path.stat().st_mtime_ns == stamp
    assert menu.view["title"] == "Coins and credits"


def test_every_coin_setting(cabinet):
    menu = Driver(cabinet)
    menu.choose("Coins")
    for label, value in (("Coins per credit", "4"), ("Songs per credit", "5"),
                         ("Most credits", "50"), ("Event mode", "on")):
        menu.choose(label)
        menu.pick(value)
    config = load_config(cabinet.config.source)
    assert (config["cabinet.coins_per_credit"], config["cabinet.songs_per_credit"],
            config["cabinet.max_credits"], config["cabinet.event_mode"]) == (4, 5, 50, True)
    assert cabinet.credits.credits.rules == CreditRules.from_config(config)


def test_a_service_credit_in_pay_mode(cabinet):
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Give a service credit")
    assert menu.view["message"] == "service credits are for pay mode"
    menu.choose("Coin mode")
    menu.pick("pay")
    menu.choose("Give a service credit")
    assert cabinet.credits.credits.state().credits == 1
    assert menu.view["message"] == "service credit given: CREDIT 1"


def test_judge_strictness_sets_the_judge_window(cabinet):
    menu = Driver(cabinet)
    assert menu.view["items"][2]["value"] == "normal"
    menu.choose("Judge")
    assert menu.view["options"] == ["hard (0.15 s)", "normal (0.20 s)", "easy (0.25 s)"]
    menu.pick("hard")
    assert cabinet.config["evaluation.judge_window_s"] == 0.15
    assert cabinet.settings.judge_window_s == 0.15
    assert menu.view["items"][2]["value"] == "hard"


def test_a_judge_window_set_by_hand_is_shown_and_kept_unless_changed(cabinet):
    cabinet.config = load_config(_write(cabinet, "judge_window_s = 0.2", "judge_window_s = 0.18"))
    menu = Driver(cabinet)
    assert menu.view["items"][2]["value"] == "custom (0.18 s)"
    menu.choose("Judge")
    assert menu.view["value"] == "0.18 (as set)"
    menu.press(Action.SELECT)
    assert cabinet.config["evaluation.judge_window_s"] == 0.18


def test_tracker_choice_offers_what_the_setting_accepts(cabinet):
    menu = Driver(cabinet)
    menu.choose("Tracker")
    menu.choose("Tracker source")
    assert menu.view["title"] == "Tracker source"
    accepted = [s for s in SETTINGS if s.name == "tracker.source"][0]
    assert menu.view["options"] == [name for name in ("auto", "usb", "natnet", "camera",
                                                      "replay", "synthetic")
                                    if accepted.check(name) is None]
    menu.pick("synthetic")
    assert cabinet.config["tracker.source"] == "synthetic"
    assert menu.view["items"][0] == {"label": "Tracker source", "value": "synthetic"}


def test_a_settings_file_broken_by_hand_is_a_message_and_is_left_alone(cabinet):
    path = _write(cabinet, "[motion]", "[motion")
    broken = path.read_text()
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Coin mode")
    menu.pick("free")
    assert "not valid TOML" in menu.view["message"]
    assert path.read_text() == broken
    assert cabinet.config["cabinet.coin_mode"] == "home"


def test_settings_the_coin_rules_refuse_are_not_written(cabinet):
    path = _write(cabinet, "longer_song_s = 300.0", "longer_song_s = 100.0")
    cabinet.config = load_config(path)
    before = path.read_text()
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Event mode")
    menu.pick("on")
    assert "long_song_s" in menu.view["message"]
    assert path.read_text() == before


def test_on_defaults_the_menu_says_where_it_will_write_and_makes_a_full_file(
        cabinet, tmp_path, monkeypatch):
    workdir = tmp_path / "cabinet-folder"
    workdir.mkdir()
    monkeypatch.chdir(workdir)
    cabinet.config = defaults()
    menu = Driver(cabinet)
    assert menu.view["footer"] == ("running on defaults: the first change makes "
                                   f"{workdir / 'config.toml'}")
    menu.choose("Coins")
    menu.choose("Coin mode")
    menu.pick("free")
    assert cabinet.config.source == str(workdir / "config.toml")
    listed = tomllib.loads((workdir / "config.toml").read_text())
    flat = {f"{section}.{key}": value for section, table in listed.items()
            for key, value in table.items()}
    assert flat == {**{s.name: s.default for s in SETTINGS}, "cabinet.coin_mode": "free"}
    assert "# home (free play, no credit shown)" in (workdir / "config.toml").read_text()


def test_reset_settings_puts_the_menus_settings_back_and_keeps_the_rest(cabinet, tmp_path):
    path = _write(cabinet, 'folder = "songs"', f'folder = "{tmp_path / "songs"}"')
    cabinet.config = load_config(path)
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Coin mode")
    menu.pick("pay")
    menu.press(Action.BACK)
    menu.choose("Judge")
    menu.pick("easy")
    menu.choose("Reset settings")
    menu.pick("No")
    assert cabinet.config["cabinet.coin_mode"] == "pay"
    menu.choose("Reset settings")
    menu.pick("Yes")
    assert cabinet.config["cabinet.coin_mode"] == "home"
    assert cabinet.config["evaluation.judge_window_s"] == 0.2
    assert cabinet.config["songs.folder"] == str(tmp_path / "songs")
    assert cabinet.credits.credits.rules.mode is CoinMode.HOME


# -- sync calibration ---------------------------------------------------------------------------

def test_the_offset_is_the_median_in_5_ms_steps_when_the_taps_are_steady():
    rng = np.random.default_rng(3)
    errors = 0.042 + rng.normal(0.0, 0.010, SYNC_SAMPLES)
    result = sync_offset(errors)
    assert result.offset_ms == 5 * round(np.median(errors) * 1000 / 5)
    assert result.offset_ms % 5 == 0 and 30 <= result.offset_ms <= 55


def test_uneven_or_too_few_taps_change_nothing():
    rng = np.random.default_rng(4)
    uneven = sync_offset(0.04 + rng.normal(0.0, 0.06, SYNC_SAMPLES))
    assert uneven.offset_ms is None and uneven.spread_ms >= 30
    assert "too uneven" in uneven.text
    few = sync_offset(np.full(SYNC_SAMPLES - 1, 0.04))
    assert few.offset_ms is None and "only 23 of 24" in few.text


def test_the_offset_is_clamped_to_the_settings_range():
    assert sync_offset(np.full(SYNC_SAMPLES, 0.9)).offset_ms == OFFSET_RANGE_MS[1]
    assert sync_offset(np.full(SYNC_SAMPLES, -0.9)).offset_ms == OFFSET_RANGE_MS[0]
    offset = [s for s in SETTINGS if s.name == "plays.offset_ms"][0]
    assert offset.check(OFFSET_RANGE_MS[0]) is None and offset.check(OFFSET_RANGE_MS[1]) is None
    assert offset.check(OFFSET_RANGE_MS[0] - 1) and offset.check(OFFSET_RANGE_MS[1] + 1)


def open_sync(cabinet) -> tuple[Driver, dict]:
    menu = Driver(cabinet)
    menu.choose("Sync")
    return menu, menu.view["click"]


def tap(menu: Driver, at_s: float) -> None:
    menu.t_s = at_s
    menu.op.tick(menu.cab, at_s)
    menu.op.action(menu.cab, Action.SELECT, at_s)


def test_sync_calibration_sets_the_offset_from_taps_on_the_click(cabinet):
    menu, click = open_sync(cabinet)
    assert click["period_s"] == 0.5 and click["count_in"] == SYNC_COUNT_IN
    beat = [click["first_beat_s"] + k * click["period_s"] for k in range(click["beats"])]
    tap(menu, beat[1] + 0.2)  # during the count-in: not a sample
    jitter = np.tile([-0.012, 0.004, 0.011, -0.003], SYNC_SAMPLES // 4)
    for k, wobble in enumerate(jitter):
        tap(menu, beat[SYNC_COUNT_IN + k] + 0.037 + wobble)
        if k == 3:
            tap(menu, beat[SYNC_COUNT_IN + k] + 0.1)  # a double tap counts once
            assert menu.view["taps"] == 4
    assert menu.view["result"].startswith("taps +")
    assert cabinet.config["plays.offset_ms"] == 40  # median 38.5 ms in 5 ms steps
    assert load_config(cabinet.config.source)["plays.offset_ms"] == 40
    assert menu.view["message"].endswith("offset 0 ms -> 40 ms (saved)")
    assert menu.view["options"] == ["Again", "Back"]
    menu.pick("Back")
    assert menu.view["items"][4] == {"label": "Sync calibration", "value": "40 ms"}


def test_sync_calibration_without_enough_taps_ends_with_the_click_and_changes_nothing(cabinet):
    menu, click = open_sync(cabinet)
    for k in range(10):
        tap(menu, click["first_beat_s"] + (SYNC_COUNT_IN + k) * click["period_s"])
    menu.op.tick(cabinet, click["first_beat_s"] + click["beats"] * click["period_s"])
    assert menu.view["result"] == "only 10 of 24 beats tapped: try again"
    assert cabinet.config["plays.offset_ms"] == 0
    menu.pick("Again")
    assert menu.view["page"] == "sync" and menu.view["taps"] == 0 and menu.view["result"] is None


# -- the tracker test ---------------------------------------------------------------------------

def test_tracker_test_shows_the_markers_rate_visibility_and_drops(cabinet):
    machine = Machine(cabinet, {"attract": lambda: Idle("attract"), "operator": lambda: Operator(
        diagnose=lambda config: [])}, FLOW)
    machine.begin(0.0)
    machine.action(Action.SERVICE, 0.0)
    for _ in range(3):
        machine.action(Action.RIGHT, 0.0)
    machine.action(Action.SELECT, 0.0)  # Tracker
    machine.action(Action.RIGHT, 0.0)
    machine.action(Action.SELECT, 0.0)  # Tracker test
    assert machine.view(0.0)["notice"] == "no frames from the tracker yet"
    assert machine.watching
    positions = np.array([[0.0, 1.6, 0.0], [-0.3, 1.0, 0.0], [0.3, 1.0, 0.0],
                          [-0.1, 0.05, 0.0], [0.1, 0.05, 0.0]])
    sequence = [n for n in range(0, 130) if not 50 <= n < 60]  # ten dropped on the way
    for n in sequence:
        visible = np.array([True, n % 4 != 0, True, True, n < 100])
        t_s = 1.0 + n / 120.0
        machine.frame(MarkerFrame(t_s, positions, visible, sequence=n), t_s)
    machine.frame(StatusEvent(2.1, SourceStatus.LOST, "the cable is out"), 2.1)
    view = machine.view(2.1)
    assert view["page"] == "tracker_test"
    assert view["frames"] == len(sequence) and view["dropped"] == 10
    # frames delivered over the last second: 120 Hz less the ten lost in it
    assert view["rate_hz"] == pytest.approx(110.0, abs=0.5)
    assert view["status"] == "lost: the cable is out"
    head, left_hand, _, _, right_foot = view["markers"]
    assert head == {"name": "head", "visible": True, "estimated": False,
                    "position_m": [0.0, 1.6, 0.0], "seen": 1.0}
    assert left_hand["seen"] == pytest.approx(0.75, abs=0.02)
    assert right_foot["visible"] is False and right_foot["position_m"] is None
    # the last second holds frames 9 to 129 less the ten lost: 111, of which 81 before 100
    assert right_foot["seen"] == pytest.approx(81 / 111, abs=0.01)
    machine.action(Action.SELECT, 2.2)
    assert machine.view(2.2)["title"] == "Tracker"


def test_devices_page_shows_the_doctors_report(cabinet):
    menu = Driver(cabinet)
    menu.choose("Tracker")
    menu.choose("Devices")
    assert menu.view["lines"] == ["USB: a fake tracker"]


# -- bookkeeping --------------------------------------------------------------------------------

def test_bookkeeping_shows_coins_by_day_and_week_and_plays_per_song(cabinet):
    store = cabinet.credits.store
    for days_ago in (0, 0, 1, 8):
        cabinet.credits.credits.insert_coin(EVENING - timedelta(days=days_ago))
    store.record_play(EVENING, "alpha", score=80.0, grade="A", moment_score=70.0, stages=1)
    store.record_play(EVENING, "alpha", score=60.0, grade="C", moment_score=50.0, stages=1)
    menu = Driver(cabinet)
    menu.choose("Bookkeeping")
    lines = list(menu.view["lines"])
    while len(lines) < menu.view["count"]:
        menu.press(Action.RIGHT)
        lines += menu.view["lines"]
    assert lines[0] == "Coins in all: 4"
    assert "  Wed 2026-12-16     2" in lines and "  Tue 2026-12-15     1" in lines
    assert "  2026-W51     3" in lines and "  2026-W50     1" in lines
    assert "  Mon 0  Tue 2  Wed 2  Thu 0  Fri 0  Sat 0  Sun 0" in lines
    assert "  21h 4" in lines
    assert "  alpha: 2 plays, 2 stages, best 80, mean 70" in lines


def test_clearing_the_bookkeeping_asks_and_keeps_the_credits(cabinet):
    menu = Driver(cabinet)
    menu.choose("Coins")
    menu.choose("Coin mode")
    menu.pick("pay")
    menu.press(Action.COIN, Action.COIN)
    menu.press(Action.BACK)
    menu.choose("Clear bookkeeping")
    menu.pick("No")
    assert cabinet.credits.store.coins_total() == 2
    menu.choose("Clear bookkeeping")
    menu.pick("Yes")
    assert cabinet.credits.store.coins_total() == 0
    assert cabinet.credits.credits.state().credits == 2
    assert menu.view["message"] == "bookkeeping cleared"
    menu.choose("Bookkeeping")
    assert menu.view["lines"][0].startswith("Coins since 2026-12-16 21:")


def test_a_settings_file_that_cannot_be_written_is_a_message(cabinet, tmp_path):
    elsewhere = tmp_path / "gone"
    elsewhere.mkdir()
    shutil.copy(cabinet.config.source, elsewhere / "config.toml")
    cabinet.config = load_config(elsewhere / "config.toml")
    shutil.rmtree(elsewhere)  # the settings' folder unmounted under the running cabinet
    menu = Driver(cabinet)
    menu.choose("Judge")
    menu.pick("easy")
    assert menu.view["message"].startswith(f"cannot write {elsewhere / 'config.toml'}")
    assert cabinet.config["evaluation.judge_window_s"] == 0.2


def test_the_song_list_page_follows_the_file_edited_while_it_is_shown(cabinet):
    menu = Driver(cabinet)
    menu.choose("Songs")
    assert menu.view["items"][1]["value"] == "on"
    songs = SongList.load(cabinet.songs_folder)
    songs.set_enabled("bravo", False)
    songs.save()  # another hand (`clonemotion songs disable bravo`) while the menu is open
    assert menu.view["items"][1]["value"] == "off"
