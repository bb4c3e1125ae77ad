"""The cabinet as a state machine: screens that take input actions and time, and one table that
decides where each of their outcomes leads.

A :class:`State` is one screen's logic (attract, song select, play, ...). It is told when it is
entered, gets the cabinet's input actions and the time, and answers with an *outcome* — a word
such as ``"timeout"``, ``"chosen"`` or ``"finished"`` — or None to stay. Where an outcome leads
is written in one place, :data:`FLOW` (a branch that depends on the cabinet, such as "are there
stages left?", is a small function there), so the whole game's flow reads as one table and is
tested without a window. States hold no GL objects and draw nothing: :meth:`State.view` gives
the renderer a plain description of what to show.

The service key is the cabinet's, not a screen's: from any state it opens the operator menu,
and leaving the menu returns to the attract loop (:class:`Machine`).

Time is an argument everywhere (``now_s``, seconds on the host's clock or a simulated one).
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol


class Action(enum.Enum):
    """The cabinet's buttons (and what the tracker's gestures stand for)."""

    COIN = "coin"
    START = "start"
    SERVICE = "service"
    TEST = "test"
    LEFT = "left"
    RIGHT = "right"
    SELECT = "select"
    BACK = "back"


class State(Protocol):
    """One screen's logic. ``name`` is its key in :data:`FLOW`."""

    name: str

    def enter(self, cabinet: Any, now_s: float) -> None: ...

    def action(self, cabinet: Any, action: Action, now_s: float) -> str | None: ...

    def tick(self, cabinet: Any, now_s: float) -> str | None: ...

    def view(self, cabinet: Any, now_s: float) -> dict: ...


Branch = Callable[[Any], str]


@dataclass(frozen=True)
class Transition:
    """A change of screen, for logs, tests and the headless host's printout."""

    t_s: float
    origin: str
    outcome: str
    target: str


@dataclass
class Machine:
    """Runs the states: feeds them actions and time, follows :data:`FLOW` on their outcomes.

    ``states`` maps a state's name to a factory making a fresh state each time it is entered
    (a screen starts over each time it is shown).
    """

    cabinet: Any
    states: dict[str, Callable[[], State]]
    flow: dict[tuple[str, str], str | Branch]
    start: str = "attract"
    service_state: str = "operator"
    transitions: list[Transition] = field(default_factory=list)
    state: State | None = None
    gestures: Any = None  # turns tracker frames into actions on the screens that do not watch

    def begin(self, now_s: float) -> None:
        self._enter(self.start, now_s)

    def _enter(self, name: str, now_s: float) -> None:
        if name not in self.states:
            raise KeyError(f"no state {name!r} (the flow names a screen that does not exist)")
        self.state = self.states[name]()
        self.state.enter(self.cabinet, now_s)

    def _follow(self, outcome: str | None, now_s: float) -> None:
        # An entered state may finish at once (a play with nothing to play): follow on, within
        # a bound, so a loop in the flow is an error rather than a hang.
        for _ in range(32):
            if outcome is None:
                return
            origin = self.state.name
            target = self.flow.get((origin, outcome), self.flow.get(("*", outcome)))
            if target is None:
                raise KeyError(f"the flow says nothing of {origin!r} ending {outcome!r}")
            if callable(target):
                target = target(self.cabinet)
            self.transitions.append(Transition(now_s, origin, outcome, target))
            self._enter(target, now_s)
            outcome = self.state.tick(self.cabinet, now_s)
        raise RuntimeError("the flow went round 32 screens without stopping")

    def action(self, action: Action, now_s: float) -> None:
        """A button pressed (after debouncing)."""
        if action is Action.SERVICE and self.state.name != self.service_state:
            self.transitions.append(Transition(now_s, self.state.name, "service",
                                               self.service_state))
            self._enter(self.service_state, now_s)
            return
        self._follow(self.state.action(self.cabinet, action, now_s), now_s)

    def tick(self, now_s: float) -> None:
        """Time passed; states with timers or plays in progress move on."""
        self._follow(self.state.tick(self.cabinet, now_s), now_s)

    def frame(self, frame: Any, now_s: float) -> None:
        """A tracker frame (host time): the screens that watch the player take it; on the
        others it may be a gesture (a hand held up, a step aside) that acts as a button."""
        watch = getattr(self.state, "frame", None)
        if watch is not None:
            self._follow(watch(self.cabinet, frame, now_s), now_s)
        elif self.gestures is not None:
            for action in self.gestures.update(frame):
                self.action(action, now_s)

    @property
    def watching(self) -> bool:
        """Whether the screen shown watches the player (calibration, play, practice)."""
        return hasattr(self.state, "frame")

    def view(self, now_s: float) -> dict:
        return {"state": self.state.name, **self.state.view(self.cabinet, now_s)}

    def dance(self, now_s: float) -> Any:
        """What the screen shown dances (a ``states.Dance``), or None: the display's character."""
        dance = getattr(self.state, "dance", None)
        return None if dance is None else dance(self.cabinet, now_s)
