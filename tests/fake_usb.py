"""A simulated USB tracker behind pyusb's backend interface, so the tests run the real pyusb core
(``usb.core.find``, ``Device.read``, ``ctrl_transfer``, string descriptors) without libusb or
hardware.

A :class:`FakeTracker` speaks ``docs/usb-tracker-protocol.md``: it answers IDENTIFY, START,
STOP and SET_RATE and, once started, hands out what the test scripted with :meth:`feed`
(report bytes, :data:`TIMEOUT`, :data:`STALL`) and then, when the script is empty, what its
``stream`` callable makes (or a timeout). :meth:`FakeBackend.unplug` and :meth:`FakeBackend.plug`
pull and reinsert it; every call on a handle opened before an unplug fails like libusb's
``LIBUSB_ERROR_NO_DEVICE`` (errno ENODEV).
"""

from __future__ import annotations

import errno
import threading
import time
from collections import deque
from collections.abc import Callable
from types import SimpleNamespace

import usb.backend
import usb.core

from clonemotion.tracking import usbproto

TIMEOUT = "timeout"  # the next read times out
STALL = "stall"  # the next read fails with a halted endpoint (EPIPE)
ENDPOINT_IN = 0x81


def _descriptor(**fields) -> SimpleNamespace:
    return SimpleNamespace(extra_descriptors=[], **fields)


class FakeTracker:
    """One simulated tracker; ``stream(sequence)`` gives the report to send when nothing is
    scripted (None: a timeout)."""

    def __init__(self, *, vendor_id: int = usbproto.DEFAULT_VENDOR_ID, product_id: int = 0x0001,
                 serial: str = "CM-0001", identity: usbproto.Identity | None = None,
                 stream: Callable[[int], bytes | None] | None = None,
                 interface_class: int = usbproto.INTERFACE_CLASS) -> None:
        self.vendor_id, self.product_id, self.serial = vendor_id, product_id, serial
        self.identity = identity or usbproto.Identity(
            1, usbproto.CAP_POINTS_F32 | usbproto.CAP_MARKER_IDS, 2, 16, 30, 250, 120, 0x0100)
        self.stream = stream
        self.interface_class = interface_class
        self.script: deque = deque()
        self.lock = threading.Lock()
        self.started = False
        self.rate_hz = self.identity.rate_hz
        self.requests: list[tuple[int, int]] = []  # (bRequest, wValue) of vendor requests
        self.sequence = 0
        self.claimed = False
        self.halts_cleared = 0
        self.generation = 0  # bumped by each unplug: older handles are dead
        self.plugged = True
        self.address = 5
        self.reads_while_stopped = 0

    def feed(self, *items) -> None:
        with self.lock:
            self.script.extend(items)

    def next_item(self):
        with self.lock:
            if self.script:
                return self.script.popleft()
        if self.stream is not None:
            report = self.stream(self.sequence)
            if report is not None:
                self.sequence += 1
            return report if report is not None else TIMEOUT
        return TIMEOUT


class _Handle:
    def __init__(self, tracker: FakeTracker) -> None:
        self.tracker = tracker
        self.generation = tracker.generation


class FakeBackend(usb.backend.IBackend):
    """pyusb backend holding the plugged-in :class:`FakeTracker` objects."""

    def __init__(self, *trackers: FakeTracker, read_wait_s: float = 0.002) -> None:
        super().__init__()
        self.trackers: list[FakeTracker] = list(trackers)
        self.read_wait_s = read_wait_s  # how long an empty read blocks, so a reader never spins
        self.opens = 0

    # --- plugging -------------------------------------------------------------------------
    def unplug(self, tracker: FakeTracker) -> None:
        tracker.plugged = False
        tracker.generation += 1
        tracker.started = False
        tracker.claimed = False
        self.trackers.remove(tracker)

    def plug(self, tracker: FakeTracker) -> None:
        tracker.plugged = True
        tracker.address += 1  # a replugged device gets a new address, as on a real bus
        self.trackers.append(tracker)

    # --- descriptors ----------------------------------------------------------------------
    def enumerate_devices(self):
        return list(self.trackers)

    def get_device_descriptor(self, dev: FakeTracker):
        return _descriptor(
            bLength=18, bDescriptorType=1, bcdUSB=0x0200, bDeviceClass=0, bDeviceSubClass=0,
            bDeviceProtocol=0, bMaxPacketSize0=64, idVendor=dev.vendor_id,
            idProduct=dev.product_id, bcdDevice=0x0100, iManufacturer=1, iProduct=2,
            iSerialNumber=3, bNumConfigurations=1, address=dev.address, bus=1, port_number=2,
            port_numbers=(2,), speed=2)

    def get_configuration_descriptor(self, dev, config):
        if config != 0:
            raise IndexError(config)
        return _descriptor(bLength=9, bDescriptorType=2, wTotalLength=25, bNumInterfaces=1,
                           bConfigurationValue=1, iConfiguration=0, bmAttributes=0x80,
                           bMaxPower=50)

    def get_interface_descriptor(self, dev, intf, alt, config):
        if config != 0 or intf != 0 or alt != 0:
            raise IndexError((intf, alt))
        return _descriptor(bLength=9, bDescriptorType=4, bInterfaceNumber=0,
                           bAlternateSetting=0, bNumEndpoints=1,
                           bInterfaceClass=dev.interface_class,
                           bInterfaceSubClass=usbproto.INTERFACE_SUBCLASS,
                           bInterfaceProtocol=usbproto.INTERFACE_PROTOCOL, iInterface=0)

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        if ep != 0:
            raise IndexError(ep)
        return _descriptor(bLength=7, bDescriptorType=5, bEndpointAddress=ENDPOINT_IN,
                           bmAttributes=0x03, wMaxPacketSize=64, bInterval=1, bRefresh=0,
                           bSynchAddress=0)

    # --- handles --------------------------------------------------------------------------
    def _alive(self, handle: _Handle) -> FakeTracker:
        tracker = handle.tracker
        if not tracker.plugged or handle.generation != tracker.generation:
            raise usb.core.USBError("No such device (it may have been disconnected)",
                                    -4, errno.ENODEV)
        return tracker

    def open_device(self, dev: FakeTracker):
        if not dev.plugged:
            raise usb.core.USBError("No such device", -4, errno.ENODEV)
        self.opens += 1
        return _Handle(dev)

    def close_device(self, dev_handle) -> None:
        pass

    def set_configuration(self, dev_handle, config_value) -> None:
        self._alive(dev_handle)

    def get_configuration(self, dev_handle) -> int:
        self._alive(dev_handle)
        return 1

    def claim_interface(self, dev_handle, intf) -> None:
        self._alive(dev_handle).claimed = True

    def release_interface(self, dev_handle, intf) -> None:
        self._alive(dev_handle).claimed = False

    def clear_halt(self, dev_handle, ep) -> None:
        self._alive(dev_handle).halts_cleared += 1

    # --- transfers ------------------------------------------------------------------------
    def intr_read(self, dev_handle, ep, intf, buff, timeout):
        tracker = self._alive(dev_handle)
        if not tracker.started:
            tracker.reads_while_stopped += 1
            time.sleep(self.read_wait_s)
            raise usb.core.USBTimeoutError("Operation timed out", -7, errno.ETIMEDOUT)
        item = tracker.next_item()
        if item == TIMEOUT:
            time.sleep(self.read_wait_s)
            raise usb.core.USBTimeoutError("Operation timed out", -7, errno.ETIMEDOUT)
        if item == STALL:
            raise usb.core.USBError("Pipe error", -9, errno.EPIPE)
        data = bytes(item)
        if len(data) > len(buff):
            raise usb.core.USBError("Overflow", -8, errno.EOVERFLOW)
        buff[:len(data)] = type(buff)("B", data)
        return len(data)

    def ctrl_transfer(self, dev_handle, bmRequestType, bRequest, wValue, wIndex, data,
                      timeout):
        tracker = self._alive(dev_handle)
        if bmRequestType == 0x80 and bRequest == 6 and wValue >> 8 == 3:  # string descriptor
            index = wValue & 0xFF
            if index == 0:
                payload = bytes([4, 3, 0x09, 0x04])
            else:
                text = {1: "CloneMotion test", 2: "Fake tracker", 3: tracker.serial}[index]
                encoded = text.encode("utf-16-le")
                payload = bytes([2 + len(encoded), 3]) + encoded
            return self._answer(data, payload)
        if bmRequestType == usbproto.REQUEST_TYPE_IN and bRequest == usbproto.Request.IDENTIFY:
            tracker.requests.append((bRequest, wValue))
            return self._answer(data, tracker.identity.encode())
        if bmRequestType == usbproto.REQUEST_TYPE_OUT:
            tracker.requests.append((bRequest, wValue))
            if bRequest == usbproto.Request.START:
                tracker.started = True
                return 0
            if bRequest == usbproto.Request.STOP:
                tracker.started = False
                return 0
            if bRequest == usbproto.Request.SET_RATE:
                low, high = tracker.identity.min_rate_hz, tracker.identity.max_rate_hz
                if not low <= wValue <= high:
                    raise usb.core.USBError("Pipe error", -9, errno.EPIPE)
                tracker.rate_hz = wValue
                return 0
        raise usb.core.USBError("Pipe error", -9, errno.EPIPE)

    @staticmethod
    def _answer(buff, payload: bytes) -> int:
        size = min(len(buff), len(payload))
        buff[:size] = type(buff)("B", payload[:size])
        return size
