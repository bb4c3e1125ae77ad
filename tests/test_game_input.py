"""The cabinet's buttons (clonemotion.game.input): keys and joystick to actions from the
[input] settings, and the coin switch's debounce, on explicit timelines."""

from __future__ import annotations

import os
from types import SimpleNamespace

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from clonemotion.config import defaults, parse_config  # noqa: E402
from clonemotion.errors import ConfigError  # noqa: E402
from clonemotion.game.input import Debouncer, InputMapper, key_code, pygame_types  # noqa: E402
from clonemotion.game.machine import Action  # noqa: E402

T = pygame_types()


def key(name: str, down: bool = True) -> SimpleNamespace:
    return SimpleNamespace(type=T.key_down if down else T.key_up, key=key_code(name))


def button(number: int, down: bool = True, joy: int = 0) -> SimpleNamespace:
    return SimpleNamespace(type=T.button_down if down else T.button_up, button=number,
                           instance_id=joy)


def hat(x: int, joy: int = 0) -> SimpleNamespace:
    return SimpleNamespace(type=T.hat, hat=0, value=(x, 0), instance_id=joy)


def axis(value: float, number: int = 0, joy: int = 0) -> SimpleNamespace:
    return SimpleNamespace(type=T.axis, axis=number, value=value, instance_id=joy)


# -- the coin switch ------------------------------------------------------------------------

def test_a_bouncing_closure_is_one_coin_and_the_next_coin_counts():
    coin = Debouncer(gap_ms=100)
    t = {"first": 10.0, "bounce": 10.004, "bounce_again": 10.03, "second_coin": 10.25}
    counted = coin.press(t["first"])
    counted += coin.release(t["first"] + 0.002)
    counted += coin.press(t["bounce"]) + coin.release(t["bounce"] + 0.001)
    counted += coin.press(t["bounce_again"]) + coin.release(t["bounce_again"] + 0.02)
    assert counted == 1
    assert coin.press(t["second_coin"]) == 1


def test_a_switch_held_closed_is_one_coin():
    coin = Debouncer(gap_ms=100)
    assert coin.press(1.0) == 1
    assert [coin.poll(1.0 + k) for k in range(1, 5)] == [0, 0, 0, 0]
    assert coin.release(6.0) == 0


def test_with_a_minimum_pulse_a_spike_is_noise_and_a_real_pulse_counts():
    coin = Debouncer(gap_ms=100, min_pulse_ms=30)
    t = {"spike": 2.0, "coin": 3.0}
    assert coin.press(t["spike"]) == 0
    assert coin.release(t["spike"] + 0.010) == 0  # 10 ms: noise
    assert coin.press(t["coin"]) == 0  # not yet known to be a coin
    assert coin.poll(t["coin"] + 0.020) == 0
    assert coin.poll(t["coin"] + 0.035) == 1  # held 35 ms: a coin, counted once
    assert coin.release(t["coin"] + 0.060) == 0


def test_with_a_minimum_pulse_a_pulse_counts_at_its_release():
    coin = Debouncer(gap_ms=100, min_pulse_ms=30)
    assert coin.press(5.0) == 0
    assert coin.release(5.05) == 1


def test_no_gap_counts_every_closure():
    coin = Debouncer(gap_ms=0)
    assert sum(coin.press(t) + coin.release(t + 0.001) for t in (1.0, 1.01, 1.02)) == 3


# -- keys and joystick ------------------------------------------------------------------------

def mapper(text: str = "") -> InputMapper:
    return InputMapper.from_config(parse_config(text) if text else defaults())


def test_default_keys_give_the_cabinet_actions_on_the_way_down():
    inputs = mapper()
    events = [key(name) for name in ("return", "9", "f2", "left", "right", "space", "escape")]
    assert inputs.actions(events, 0.0) == [Action.START, Action.SERVICE, Action.TEST,
                                           Action.LEFT, Action.RIGHT, Action.SELECT,
                                           Action.BACK]
    assert inputs.actions([key("return", down=False), key("a")], 0.1) == []


def test_coin_key_is_debounced():
    inputs = mapper()
    assert inputs.actions([key("5"), key("5", down=False)], 1.0) == [Action.COIN]
    assert inputs.actions([key("5"), key("5", down=False)], 1.05) == []  # a bounce
    assert inputs.actions([key("5")], 1.5) == [Action.COIN]


def test_coin_line_wired_to_a_key_and_a_button_is_one_switch():
    inputs = mapper()
    assert inputs.actions([key("5"), button(8)], 1.0) == [Action.COIN]
    assert inputs.actions([key("5", down=False)], 1.2) == []  # the button still holds it
    assert inputs.actions([key("5")], 1.3) == []
    assert inputs.actions([key("5", down=False), button(8, down=False)], 1.4) == []
    assert inputs.actions([button(8)], 1.6) == [Action.COIN]


def test_a_held_coin_counts_when_it_has_lasted_the_minimum_pulse_with_no_events():
    inputs = mapper("[input]\ncoin_min_pulse_ms = 40\n")
    assert inputs.actions([key("5")], 1.0) == []
    assert inputs.actions([], 1.02) == []
    assert inputs.actions([], 1.05) == [Action.COIN]
    assert inputs.actions([key("5", down=False)], 1.2) == []


def test_joystick_buttons_and_hat():
    inputs = mapper()
    assert inputs.actions([button(9), button(0), button(1), button(10), button(11)], 0.0) == [
        Action.START, Action.SELECT, Action.BACK, Action.SERVICE, Action.TEST]
    assert inputs.actions([button(9, down=False), button(7)], 0.1) == []
    assert inputs.actions([hat(-1), hat(-1), hat(0), hat(1), hat(0)], 0.2) == [
        Action.LEFT, Action.RIGHT]


def test_stick_presses_once_per_push_with_hysteresis():
    inputs = mapper()
    pushes = [axis(-0.8), axis(-0.9), axis(-0.4), axis(-0.6),  # one push left, wobbling
              axis(0.1),  # back to the middle
              axis(-0.7),  # left again
              axis(0.2), axis(0.95), axis(0.3)]  # right (0.3 is not yet released)
    assert inputs.actions(pushes, 0.0) == [Action.LEFT, Action.LEFT, Action.RIGHT]
    assert inputs.actions([axis(-0.9, number=1)], 0.1) == []  # another axis is not mapped
    assert inputs.actions([axis(0.4), axis(0.9)], 0.2) == []  # still the same push right
    assert inputs.actions([axis(-0.1), axis(0.9)], 0.3) == [Action.RIGHT]  # released, pushed


def test_two_joysticks_keep_their_own_stick():
    inputs = mapper()
    assert inputs.actions([axis(-0.9, joy=0), axis(-0.9, joy=1)], 0.0) == [Action.LEFT,
                                                                            Action.LEFT]


def test_no_axis_setting_leaves_the_stick_unmapped():
    assert mapper("[input]\njoystick_axis = -1\n").actions([axis(-0.9)], 0.0) == []


def test_an_action_may_have_several_keys_and_one_may_have_none():
    inputs = mapper('[input]\nkeys = { coin = "c", start = ["1", "keypad enter"] }\n')
    assert inputs.actions([key("1"), key("keypad enter"), key("return")], 0.0) == [
        Action.START, Action.START]
    assert inputs.actions([key("c")], 1.0) == [Action.COIN]


@pytest.mark.parametrize("text, phrase", [
    ('[input]\nkeys = { coin = "flux capacitor" }\n', "is not a key name"),
])
def test_an_unknown_key_name_is_a_config_error(text, phrase):
    with pytest.raises(ConfigError, match=phrase):
        mapper(text)


@pytest.mark.parametrize("text, phrase", [
    ('[input]\nkeys = { jump = "j" }\n', "unknown action"),
    ('[input]\nkeys = { start = "return", select = "Return" }\n', "to both start and select"),
    ('[input]\nkeys = { start = 5 }\n', "must give start a key name"),
    ('[input]\nkeys = { start = "" }\n', "must give start a key name"),
    ('[input]\njoystick_buttons = { coin = "eight" }\n', "button number"),
    ('[input]\njoystick_buttons = { coin = -1 }\n', "button number"),
    ('[input]\njoystick_buttons = { coin = 3, back = [3] }\n', "to both coin and back"),
    ('[input]\ncoin_gap_ms = 5000\n', "between 0 and 2000"),
])
def test_bad_input_settings_are_refused_when_the_file_is_read(text, phrase):
    with pytest.raises(ConfigError, match=phrase):
        parse_config(text, "cabinet.toml")


def test_left_and_right_repeat_while_held_and_stop_on_release():
    inputs = mapper()
    t = {"press": 1.0, "first_repeat": 1.5, "second_repeat": 1.65, "release": 1.7}
    assert inputs.actions([key("right")], t["press"]) == [Action.RIGHT]
    assert inputs.actions([], 1.4) == []
    assert inputs.actions([], t["first_repeat"]) == [Action.RIGHT]
    assert inputs.actions([], 1.6) == []
    assert inputs.actions([], t["second_repeat"]) == [Action.RIGHT]
    assert inputs.actions([key("right", down=False)], t["release"]) == []
    assert inputs.actions([], 3.0) == []


def test_a_stall_gives_one_repeat_not_a_burst():
    inputs = mapper()
    inputs.actions([hat(-1)], 0.0)
    assert inputs.actions([], 5.0) == [Action.LEFT]
    assert inputs.actions([hat(0)], 5.05) == []
    assert inputs.actions([], 6.0) == []


def test_select_start_and_back_do_not_repeat():
    inputs = mapper()
    inputs.actions([key("space"), key("return"), button(1)], 0.0)
    assert inputs.actions([], 2.0) == []


def test_a_held_stick_repeats_and_turning_it_over_starts_again():
    inputs = mapper()
    assert inputs.actions([axis(-0.9)], 0.0) == [Action.LEFT]
    assert inputs.actions([], 0.5) == [Action.LEFT]
    assert inputs.actions([axis(0.9)], 0.55) == [Action.RIGHT]  # straight over to the right
    assert inputs.actions([], 0.7) == []  # the left repeat went with the left push
    assert inputs.actions([], 1.05) == [Action.RIGHT]
