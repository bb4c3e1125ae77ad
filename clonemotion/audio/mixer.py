"""The sound device: pygame.mixer opened from the ``[audio]`` settings, or a silent stand-in.

A cabinet without a sound device (or whose device fails) must still play: the game then runs
on the system clock. So :func:`open_mixer` never raises to the game. When the mixer does not
open it gives a :class:`Mixer` whose ``available`` is False and whose ``problem`` says, in words
an operator can act on, what is wrong; everything that plays through it then stays silent.

The output format is fixed: :data:`RATE_HZ` samples per second, signed 16-bit, stereo
(:data:`CHANNELS`), with the configured buffer (``audio.buffer_samples``): the mixer takes one
buffer at a time from the game, so its position moves in steps of a buffer
(1024 samples: 23 ms) and its output is late by about that much.

pygame.mixer is process-wide state: one :class:`Mixer` is open at a time; :meth:`Mixer.close`
shuts it (tests open and close one each).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from clonemotion.runtime import c_stderr_silenced

RATE_HZ = 44100
CHANNELS = 2
SAMPLE_SIZE = -16  # pygame's spelling of signed 16-bit
MIXER_CHANNELS = 16  # mixing channels for sounds (the music has its own stream)
JUDGEMENT_CHANNEL = 0  # reserved: a judgement cuts the one before, never a menu sound
INTERFACE_CHANNEL = 1  # reserved: coin, menu move/select, start
RESERVED_CHANNELS = 2
SYSTEM_CLOCK = "the game runs on the system clock"


@dataclass
class Mixer:
    """An open mixer (``available``) or the silent stand-in for one that did not open.

    ``problem`` says why there is no sound (None while there is); ``driver`` is SDL's audio
    driver when known. Volumes are 0..1 (the settings, already validated)."""

    available: bool
    problem: str | None
    buffer_samples: int
    music_volume: float
    effects_volume: float
    rate_hz: int = RATE_HZ
    channels: int = CHANNELS
    driver: str | None = None
    _open: bool = field(default=False, repr=False)

    @property
    def buffer_s(self) -> float:
        """One mixer buffer, in seconds: the step of the mixer's position."""
        return self.buffer_samples / self.rate_hz

    def fail(self, problem: str) -> None:
        """The device went away (or stopped working): everything is silent from now on."""
        if self.available:
            self.available = False
            self.problem = problem

    def close(self) -> None:
        """Shut the mixer (pygame.mixer is the process's: the next open starts afresh)."""
        self.available = False
        self.problem = self.problem or "the mixer was closed"
        if self._open:
            self._open = False
            import pygame
            try:
                pygame.mixer.quit()
            except pygame.error:  # already gone with the device
                pass


def silent_mixer(config, problem: str) -> Mixer:
    """The stand-in for a mixer that did not open: plays nothing, says why."""
    return Mixer(False, problem, int(config["audio.buffer_samples"]),
                 float(config["audio.music_volume"]), float(config["audio.effects_volume"]))


def open_mixer(config) -> Mixer:
    """pygame.mixer at 44.1 kHz, 16-bit stereo with ``audio.buffer_samples``; a silent mixer
    saying what is wrong when it cannot open (no sound device, SDL refusing the format)."""
    buffer = int(config["audio.buffer_samples"])
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as error:
        return silent_mixer(config, f"no sound: pygame is not installed ({error}); install "
                                    f"the game's requirements; {SYSTEM_CLOCK}")
    driver = os.environ.get("SDL_AUDIODRIVER") or None
    try:
        if pygame.mixer.get_init() is not None:
            pygame.mixer.quit()  # one mixer at a time, with our format
        with c_stderr_silenced():  # ALSA prints its search for a device there
            pygame.mixer.init(frequency=RATE_HZ, size=SAMPLE_SIZE, channels=CHANNELS,
                              buffer=buffer, allowedchanges=0)
        spec = pygame.mixer.get_init()
        if spec is None:
            raise pygame.error("the mixer did not start")
        if tuple(spec) != (RATE_HZ, SAMPLE_SIZE, CHANNELS):
            pygame.mixer.quit()
            raise pygame.error(f"the device gave {spec[0]} Hz, {abs(spec[1])}-bit, "
                               f"{spec[2]} channels instead of 44100 Hz 16-bit stereo")
        pygame.mixer.set_num_channels(MIXER_CHANNELS)
        pygame.mixer.set_reserved(RESERVED_CHANNELS)
        pygame.mixer.music.set_volume(float(config["audio.music_volume"]))
    except pygame.error as error:
        where = f" (SDL_AUDIODRIVER={driver})" if driver else ""
        return silent_mixer(config, f"no sound device{where}: {error}; connect speakers or "
                                    f"check the system's sound settings and `clonemotion "
                                    f"doctor`'s audio outputs; {SYSTEM_CLOCK}")
    return Mixer(True, None, buffer, float(config["audio.music_volume"]),
                 float(config["audio.effects_volume"]), driver=driver, _open=True)


def mixer_lines(mixer: Mixer) -> list[str]:
    """One line: whether the sound works, in what format, or why not."""
    if not mixer.available:
        return [f"audio: {mixer.problem}"]
    driver = f", driver {mixer.driver}" if mixer.driver else ""
    return [f"audio: sound works: {mixer.rate_hz} Hz 16-bit stereo, buffer "
            f"{mixer.buffer_samples} samples ({1000 * mixer.buffer_s:.0f} ms){driver}"]


def doctor_lines(config, mixer: Mixer | None = None) -> list[str]:
    """The doctor's lines on the sound: the settings, and whether the mixer opens (with
    ``mixer`` the one the game has open; without, one is opened and closed again — unless
    pygame's mixer is already open, which is then left alone)."""
    lines = [f"audio: music volume {config['audio.music_volume']:g}, effects volume "
             f"{config['audio.effects_volume']:g}, buffer {config['audio.buffer_samples']} "
             f"samples ({1000 * config['audio.buffer_samples'] / RATE_HZ:.0f} ms)"]
    if mixer is not None:
        return lines + mixer_lines(mixer)
    try:
        import pygame
        already = pygame.mixer.get_init() is not None
    except ImportError:
        already = False
    if already:
        return lines + ["audio: the mixer is open (the game's)"]
    probe = open_mixer(config)
    try:
        return lines + mixer_lines(probe)
    finally:
        probe.close()

