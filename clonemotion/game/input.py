"""The cabinet's buttons: keyboard keys and joystick buttons to :class:`Action`, with the coin
switch debounced.

The mapping is the ``[input]`` settings (``input.keys``, ``input.joystick_buttons``,
``input.joystick_axis``). Events are pygame's (or anything with the same attributes: ``type``,
and ``key``, ``button``, ``value`` or ``axis`` as the type has), so the mapping is tested with
plain stand-ins. pygame is imported only where key names are turned into key codes
(:meth:`InputMapper.from_config`) and joysticks are opened (:func:`open_joysticks`).

Actions come when a button goes down. Held, LEFT and RIGHT repeat (after ``REPEAT_DELAY_S``,
every ``REPEAT_EVERY_S``: running down a PIN digit or a wheel of songs); the others do not.
The coin is the other action that needs time: :class:`Debouncer` decides when a closure of the
coin switch is a coin. Time is an argument (``now_s``), as everywhere in the game.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from clonemotion.errors import ConfigError
from clonemotion.game.machine import Action

AXIS_PRESS = 0.5  # a stick pushed past half-way is a press ...
AXIS_RELEASE = 0.25  # ... and released once back within a quarter (no chatter at the edge)
REPEAT_DELAY_S = 0.5
REPEAT_EVERY_S = 0.15
REPEATING = (Action.LEFT, Action.RIGHT)


@dataclass
class Debouncer:
    """When a closure of the coin switch is a coin.

    A coin mech closes the switch once per coin, but its contacts bounce and some mechs pulse
    twice; a noisy line shows short spikes. So: a closure beginning within ``gap_ms`` of the
    last coin's is the same coin, and one that opens again before ``min_pulse_ms`` is noise.
    With ``min_pulse_ms`` 0 the coin counts the moment the switch closes; otherwise when it has
    been closed that long (at its release, or at a later call while it is held). A switch held
    closed is one coin, however long.
    """

    gap_ms: float = 100.0
    min_pulse_ms: float = 0.0
    _closed_s: float | None = None
    _counted: bool = False
    _last_coin_s: float = float("-inf")

    def press(self, now_s: float) -> int:
        """The switch closed; returns the coins this makes (0 or 1)."""
        if self._closed_s is not None:  # a second close without an open: the same closure
            return 0
        self._closed_s = now_s
        self._counted = False
        return self.poll(now_s)

    def release(self, now_s: float) -> int:
        """The switch opened; returns the coins this makes (0 or 1)."""
        coins = self.poll(now_s)
        self._closed_s = None
        return coins

    def poll(self, now_s: float) -> int:
        """Time passed with the switch as it is; returns the coins this makes (0 or 1)."""
        if self._closed_s is None or self._counted:
            return 0
        if (now_s - self._closed_s) * 1000.0 < self.min_pulse_ms:
            return 0
        self._counted = True
        if (self._closed_s - self._last_coin_s) * 1000.0 < self.gap_ms:
            return 0
        self._last_coin_s = self._closed_s
        return 1


@dataclass(frozen=True)
class EventTypes:
    """The event type numbers the mapper answers to (pygame's, from :func:`pygame_types`)."""

    key_down: int
    key_up: int
    button_down: int
    button_up: int
    hat: int
    axis: int


class InputMapper:
    """Turns input events into cabinet actions.

    ``keys`` maps key codes and ``buttons`` joystick button numbers to actions; ``axis`` is the
    joystick axis whose ends are LEFT and RIGHT (-1: none); a joystick hat's left and right are
    LEFT and RIGHT too. The COIN action goes through ``coin`` (a :class:`Debouncer`), which is
    why :meth:`actions` wants the time and should be called every step, with no events too.
    """

    def __init__(self, keys: dict[int, Action], buttons: dict[int, Action], types: EventTypes,
                 *, axis: int = 0, coin: Debouncer | None = None) -> None:
        self.keys = dict(keys)
        self.buttons = dict(buttons)
        self.types = types
        self.axis = axis
        self.coin = coin if coin is not None else Debouncer()
        self._coin_held: set[tuple] = set()
        self._stick: dict[tuple, int] = {}  # a joystick's axis: -1, 0 or +1, where it is
        self._hat: dict[Any, int] = {}
        self._held: dict[tuple, list] = {}  # source -> [action, when it next repeats]

    @classmethod
    def from_config(cls, config: Any) -> InputMapper:
        """The mapper of the ``[input]`` settings; an unknown key name is a ConfigError."""
        types = pygame_types()
        keys = {}
        for action, names in _each(config["input.keys"]):
            for name in names:
                code = key_code(name)
                if code in keys and keys[code] is not action:
                    raise ConfigError(f"input.keys: {name!r} is given to both "
                                      f"{keys[code].value} and {action.value}")
                keys[code] = action
        buttons = {number: action for action, numbers in _each(config["input.joystick_buttons"])
                   for number in numbers}
        coin = Debouncer(config["input.coin_gap_ms"], config["input.coin_min_pulse_ms"])
        return cls(keys, buttons, types, axis=config["input.joystick_axis"], coin=coin)

    def actions(self, events: Iterable[Any], now_s: float) -> list[Action]:
        """The actions of these events (in their order), and a coin that has become one."""
        out: list[Action] = []
        for event in events:
            kind = getattr(event, "type", None)
            if kind in (self.types.key_down, self.types.key_up):
                self._switch(("key", getattr(event, "key", None)),
                             self.keys.get(getattr(event, "key", None)),
                             kind == self.types.key_down, now_s, out)
            elif kind in (self.types.button_down, self.types.button_up):
                joystick = _joystick(event)
                self._switch(("button", joystick, getattr(event, "button", None)),
                             self.buttons.get(getattr(event, "button", None)),
                             kind == self.types.button_down, now_s, out)
            elif kind == self.types.hat:
                value = getattr(event, "value", (0, 0))
                x = int(value[0]) if value else 0
                self._direction(self._hat, ("hat", _joystick(event), getattr(event, "hat", 0)),
                                x, now_s, out)
            elif kind == self.types.axis and self.axis >= 0 \
                    and getattr(event, "axis", None) == self.axis:
                joystick = _joystick(event)
                value = float(getattr(event, "value", 0.0))
                side = self._stick.get(("axis", joystick), 0)
                if abs(value) >= AXIS_PRESS:
                    side = 1 if value > 0 else -1
                elif abs(value) <= AXIS_RELEASE:
                    side = 0
                self._direction(self._stick, ("axis", joystick), side, now_s, out)
        for held in self._held.values():
            if now_s >= held[1]:  # one repeat a call at most: no burst after a stall
                out.append(held[0])
                held[1] = now_s + REPEAT_EVERY_S
        if self.coin.poll(now_s):
            out.append(Action.COIN)
        return out

    def _switch(self, source: tuple, action: Action | None, down: bool, now_s: float,
                out: list[Action]) -> None:
        if action is None:
            return
        if action is not Action.COIN:
            if down:
                out.append(action)
                if action in REPEATING:
                    self._held[source] = [action, now_s + REPEAT_DELAY_S]
            else:
                self._held.pop(source, None)
            return
        # Several switches may be wired as coin (a key and a button): the line is closed
        # while any of them is.
        if down:
            was_open = not self._coin_held
            self._coin_held.add(source)
            if was_open and self.coin.press(now_s):
                out.append(Action.COIN)
        elif source in self._coin_held:
            self._coin_held.discard(source)
            if not self._coin_held and self.coin.release(now_s):
                out.append(Action.COIN)

    def _direction(self, where: dict, source: tuple, side: int, now_s: float,
                   out: list[Action]) -> None:
        was = where.get(source, 0)
        where[source] = side
        if side == was:
            return
        self._held.pop(source, None)
        if side != 0:
            action = Action.LEFT if side < 0 else Action.RIGHT
            out.append(action)
            self._held[source] = [action, now_s + REPEAT_DELAY_S]


def _joystick(event: Any) -> Any:
    return getattr(event, "instance_id", getattr(event, "joy", 0))


def _each(mapping: Any) -> list[tuple[Action, list]]:
    """(action, its keys or buttons) of an [input] table, each value a list."""
    pairs = []
    for name, given in dict(mapping).items():
        try:
            action = Action(name)
        except ValueError:
            raise ConfigError(f"[input] names an unknown action {name!r}; the actions are "
                              f"{', '.join(a.value for a in Action)}") from None
        pairs.append((action, list(given) if isinstance(given, list) else [given]))
    return pairs


def _pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    return pygame


def pygame_types() -> EventTypes:
    pygame = _pygame()
    return EventTypes(pygame.KEYDOWN, pygame.KEYUP, pygame.JOYBUTTONDOWN, pygame.JOYBUTTONUP,
                      pygame.JOYHATMOTION, pygame.JOYAXISMOTION)


def key_code(name: str) -> int:
    """pygame's key code of a key name ("5", "return", "left shift"); ConfigError if none."""
    pygame = _pygame()
    with warnings.catch_warnings():
        # Names resolve from SDL's table; without pygame.init() pygame warns all the same.
        warnings.simplefilter("ignore")
        try:
            return pygame.key.key_code(name.strip())
        except (ValueError, AttributeError):
            raise ConfigError(f"input.keys: {name!r} is not a key name pygame knows (try "
                              "\"5\", \"return\", \"space\", \"left\", \"f2\", \"left shift\", "
                              "\"keypad 5\")") from None


def open_joysticks() -> list[Any]:
    """Open every joystick plugged in, so that its events arrive (the window host calls this
    at start and on a JOYDEVICEADDED event)."""
    pygame = _pygame()
    pygame.joystick.init()
    return [pygame.joystick.Joystick(index) for index in range(pygame.joystick.get_count())]
