"""Time-stretching without a change of pitch: the phase vocoder that slows practice down.

Practice plays a section at ``speed`` (0.5: half speed); the music must then last ``1 / speed``
times as long at the same pitch, so the player hears the song's own notes, slower. A phase
vocoder does it over :func:`scipy.signal.stft`: the short-time spectrum is read at
``speed`` frames per output frame (magnitudes interpolated between the two frames around each
reading point) and each bin's phase is advanced by the frequency that bin really holds (its
measured phase change between those frames), so a steady tone keeps its frequency and its
phase runs on without breaks. Bins near a spectral peak take the peak's phase change
("identity phase locking", Laroche and Dolson 1999): the partials of one note stay in step, which
keeps drums and notes from sounding hollow ("phasiness"). The peaks are found once for all
channels (in their summed spectrum), so left and right keep their phase relation: the stereo
image does not smear.

Samples are ``(n, channels)`` floats at ``rate_hz``; the result has ``round(n / speed)`` frames.
Everything is one array operation per step, no loop over frames.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

FFT_SIZE = 2048  # 46 ms at 44.1 kHz: a few periods of a bass note, short enough for a drum hit
HOP = FFT_SIZE // 4  # 75 % overlap: the Hann window's sum is flat and the phases are followed
MIN_SPEED, MAX_SPEED = 0.25, 4.0
BLOCK_FRAMES = 256  # output frames made at once: about 3 s of output, a few MB per array


def time_stretch(samples: np.ndarray, speed: float, rate_hz: int = 44100) -> np.ndarray:
    """``samples`` ``(n, channels)`` played at ``speed`` without a change of pitch: float32
    ``(round(n / speed), channels)``. Speed 1 returns a copy."""
    data = np.asarray(samples, dtype=np.float32)
    if data.ndim == 1:
        data = data[:, None]
    if data.ndim != 2:
        raise ValueError(f"samples must be (n,) or (n, channels), got shape {data.shape}")
    if not (math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
        raise ValueError(f"speed must be between {MIN_SPEED} and {MAX_SPEED}, got {speed}")
    frames_out = round(len(data) / speed)
    if speed == 1.0 or len(data) == 0:
        return data.copy()
    if len(data) < FFT_SIZE:  # too short for a spectrum: a plain resampling keeps the length
        positions = np.linspace(0.0, len(data) - 1, frames_out)
        return np.stack([np.interp(positions, np.arange(len(data)), channel)
                         for channel in data.T], axis=1).astype(np.float32)
    _, _, spectrum = scipy.signal.stft(data.T, fs=rate_hz, window="hann", nperseg=FFT_SIZE,
                                       noverlap=FFT_SIZE - HOP, boundary="zeros", padded=True)
    stretched = _vocode(spectrum, speed)
    _, out = scipy.signal.istft(stretched, fs=rate_hz, window="hann", nperseg=FFT_SIZE,
                                noverlap=FFT_SIZE - HOP, boundary=True)
    out = np.asarray(out, dtype=np.float32).T
    if len(out) >= frames_out:
        return np.ascontiguousarray(out[:frames_out])
    return np.concatenate([out, np.zeros((frames_out - len(out), out.shape[1]), np.float32)])


def _vocode(spectrum: np.ndarray, speed: float) -> np.ndarray:
    """Read ``spectrum`` ``(channels, bins, frames)`` at ``speed`` frames per output frame.

    Output frames are made in blocks of :data:`BLOCK_FRAMES` (the running phase carried from
    one block to the next) so a long section never holds more than a block's temporaries."""
    frames = spectrum.shape[-1]
    bins = spectrum.shape[-2]
    # one more input frame at the end so every reading point has a frame after it
    padded = np.concatenate([spectrum, np.zeros_like(spectrum[..., :1])], axis=-1)
    magnitude = np.abs(padded)
    summed = magnitude.sum(axis=0)  # the channels' peaks: one phase structure for all
    phase = np.angle(padded)
    expected = ((2.0 * np.pi * HOP / FFT_SIZE) * np.arange(bins))[:, None].astype(np.float32)
    reading = np.arange(0.0, frames, speed)
    out = np.empty(spectrum.shape[:-1] + (len(reading),), dtype=np.complex64)
    carried = phase[..., 0].astype(np.float64)  # running phase of the next output frame
    for first in range(0, len(reading), BLOCK_FRAMES):
        at = reading[first:first + BLOCK_FRAMES]
        before = np.floor(at).astype(np.int64)
        weight = (at - before).astype(np.float32)
        shown = (1.0 - weight) * magnitude[..., before] + weight * magnitude[..., before + 1]
        read = phase[..., before]
        deviation = phase[..., before + 1] - read - expected
        deviation -= np.float32(2.0 * np.pi) * np.round(deviation / np.float32(2.0 * np.pi))
        advance = (expected + deviation).astype(np.float64)  # each bin's true phase change
        total = np.cumsum(advance, axis=-1)
        running = carried[..., None] + np.concatenate(
            [np.zeros_like(total[..., :1]), total[..., :-1]], axis=-1)
        carried = np.mod(carried + total[..., -1], 2.0 * np.pi)  # kept small: exact in float
        # identity phase locking: a bin keeps its phase relative to its peak in the frame read
        nearest = _nearest_peak(summed[:, before])[None]
        locked = (np.take_along_axis(running, nearest, axis=-2) + read
                  - np.take_along_axis(read, nearest, axis=-2))
        locked = np.mod(locked, 2.0 * np.pi).astype(np.float32)
        out[..., first:first + len(at)] = shown * np.exp(1j * locked)
    return out


def _nearest_peak(magnitude: np.ndarray) -> np.ndarray:
    """For each bin of ``magnitude`` ``(..., bins, frames)``, the index of the spectral peak
    whose region it lies in (a peak's region reaches halfway to the next peak)."""
    inner = magnitude[..., 1:-1, :]
    peak = np.zeros(magnitude.shape, dtype=bool)
    peak[..., 1:-1, :] = (inner > magnitude[..., :-2, :]) & (inner >= magnitude[..., 2:, :])
    bins = magnitude.shape[-2]
    index = np.broadcast_to(np.arange(bins)[:, None], magnitude.shape)
    below = np.maximum.accumulate(np.where(peak, index, -1), axis=-2)
    above = np.flip(np.minimum.accumulate(np.flip(np.where(peak, index, bins), axis=-2),
                                          axis=-2), axis=-2)
    use_below = (below >= 0) & ((above >= bins) | (index - below <= above - index))
    use_above = ~use_below & (above < bins)
    return np.where(use_below, below, np.where(use_above, above, index))
