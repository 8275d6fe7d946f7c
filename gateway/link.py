"""The thread that owns the serial port: open by URL, read, reopen after the port vanishes.

Framing is not done here (gateway.frames.FrameSplitter); this module only moves
bytes and reports what happened through two callbacks, called from the link
thread: `on_frame(unescaped frame)` and `on_state(up, detail)`.

On each (re)connect, when `handshake` is on, digi-xbee's XBeeDevice opens the
module over the already-open port (its AT queries: AP, HV, VR, SH, SL, NI, MY,
CE...), which checks that the module is in escaped API mode and tells its
protocol. The device is then closed again, leaving the port to this thread:
XBeeDevice's own reader counts nothing and its thread dies silently when the
port goes away, and the gateway needs both the counts and the reconnect.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import serial
from digi.xbee.comm_interface import XBeeCommunicationInterface
from digi.xbee.devices import XBeeDevice
from digi.xbee.exception import XBeeException
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.protocol import XBeeProtocol

from gateway import frames

log = logging.getLogger(__name__)

READ_TIMEOUT = 0.05  # s, how long a read blocks, so stop() is noticed promptly
RETRY_NOTICE = 5.0  # s wall between "still cannot open the port" lines while retrying


class LinkError(RuntimeError):
    """The port opened but the module on it cannot be used as configured."""


@dataclass(frozen=True)
class ModuleInfo:
    address64: str
    protocol: str  # digi-xbee's XBeeProtocol description
    family: str  # frames.FAMILY_*
    firmware: str
    hardware: str


class _PortInterface(XBeeCommunicationInterface):
    """digi-xbee's view of our port during the handshake; closing it leaves the port open."""

    def __init__(self, port: serial.SerialBase, splitter: frames.FrameSplitter) -> None:
        self._port, self._splitter = port, splitter
        self._open, self._quit = True, False
        self._ready: list[bytes] = []

    def open(self) -> None:
        self._open, self._quit = True, False

    def close(self) -> None:
        self._open = False

    @property
    def is_interface_open(self) -> bool:
        return self._open

    def wait_for_frame(self, operating_mode: OperatingMode) -> bytearray | None:
        deadline = time.monotonic() + 10 * READ_TIMEOUT
        while not self._ready and not self._quit and time.monotonic() < deadline:
            self._ready += self._splitter.feed(self._port.read(max(1, self._port.in_waiting)))
        self._quit = False  # a quit ends one wait; digi-xbee's next listener reads again
        return bytearray(self._ready.pop(0)) if self._ready else None

    def quit_reading(self) -> None:
        self._quit = True

    @property
    def timeout(self) -> float:
        return float(self._port.timeout or 0.0)

    @timeout.setter
    def timeout(self, value: float) -> None:
        pass  # the link's read timeout stays short so its thread can notice stop()

    def write_frame(self, frame: bytearray) -> None:
        self._port.write(bytes(frame))


def handshake(port: serial.SerialBase, splitter: frames.FrameSplitter, timeout: float) -> ModuleInfo:
    """Open the module with XBeeDevice, check escaped API mode, report what it is."""
    dev = XBeeDevice(comm_iface=_PortInterface(port, splitter), _sync_ops_timeout=timeout)
    try:
        dev.open()
        mode = dev.operating_mode
        if mode != OperatingMode.ESCAPED_API_MODE:
            raise LinkError(f"module is in {mode.description}; the gateway and firmware need AP=2 "
                            "(API mode with escaping)")
        proto = dev.get_protocol()
        family = frames.FAMILY_802154 if proto == XBeeProtocol.RAW_802_15_4 else frames.FAMILY_ZIGBEE
        fw = dev.get_firmware_version()
        hw = dev.get_hardware_version()
        return ModuleInfo(str(dev.get_64bit_addr()), proto.description, family,
                          fw.hex().upper() if fw else "?", hw.description if hw else "?")
    except XBeeException as exc:
        raise LinkError(f"XBee handshake failed: {exc.__class__.__name__}: {exc}") from None
    finally:
        dev.close()


class SerialLink:
    """Owns one port for the life of the gateway; writes may come from any thread."""

    def __init__(self, url: str, baud: int, on_frame: Callable[[bytes], None],
                 on_state: Callable[[bool, str, ModuleInfo | None], None], use_handshake: bool,
                 reconnect_period: float, handshake_timeout: float) -> None:
        self.url, self.baud = url, baud
        self._on_frame, self._on_state = on_frame, on_state
        self._use_handshake = use_handshake
        self._reconnect, self._hs_timeout = reconnect_period, handshake_timeout
        self.splitter = frames.FrameSplitter()
        self._port: serial.SerialBase | None = None
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="serial-link", daemon=True)
        self.connects = 0
        self.bytes_out = 0
        self.bytes_in = 0

    def start(self) -> SerialLink:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._close()

    @property
    def up(self) -> bool:
        return self._port is not None

    def write(self, data: bytes) -> bool:
        """False when the port is down or fails: the caller counts the frame as unsent."""
        with self._write_lock:
            port = self._port
            if port is None:
                return False
            try:
                port.write(data)
            except (serial.SerialException, OSError) as exc:
                log.warning("write to %s failed: %s", self.url, exc)
                return False
            self.bytes_out += len(data)
            return True

    def _close(self) -> None:
        with self._write_lock:
            port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                port.close()

    def _missing(self) -> bool:
        """A device path (not a pyserial URL) that is not there: unplugged, or a typo."""
        return "://" not in self.url and not Path(self.url).exists()

    def _run(self) -> None:
        last_error = ""
        failing_since: float | None = None
        next_notice = 0.0
        while not self._stop.is_set():
            try:
                port = serial.serial_for_url(self.url, baudrate=self.baud, timeout=READ_TIMEOUT)
            except (serial.SerialException, OSError, ValueError) as exc:
                now = time.monotonic()
                why = (f"{self.url} does not exist (not plugged in?)" if self._missing()
                       else f"cannot open {self.url}: {exc}")
                if failing_since is None:
                    failing_since = now
                if why != last_error or now >= next_notice:  # at once, then every RETRY_NOTICE
                    waited = f" for {now - failing_since:.0f} s" if now > failing_since else ""
                    log.warning("%s; retrying every %.1f s%s", why, self._reconnect, waited)
                    last_error, next_notice = why, now + RETRY_NOTICE
                self._stop.wait(self._reconnect)
                continue
            if failing_since is not None:
                log.info("%s opened after %.1f s", self.url, time.monotonic() - failing_since)
                failing_since = None
            info = None
            try:
                if self._use_handshake:
                    info = handshake(port, self.splitter, self._hs_timeout)
                    log.info("XBee %s on %s: %s, firmware %s", info.address64, self.url, info.protocol,
                             info.firmware)
                with self._write_lock:
                    self._port = port
                self.connects += 1
                last_error = ""
                self._on_state(True, f"open {self.url}", info)
                self._read(port)
                detail = "stopped"
            except (serial.SerialException, OSError) as exc:
                detail = f"{self.url} lost: {exc}"
            except LinkError as exc:
                detail = f"{self.url}: {exc}"
            was_up = self._port is not None
            self._close()
            if not was_up:
                with contextlib.suppress(serial.SerialException, OSError):
                    port.close()
            if self._stop.is_set():
                break
            log.warning("%s; reconnecting", detail)
            self._on_state(False, detail, None)
            self._stop.wait(self._reconnect)

    def _read(self, port: serial.SerialBase) -> None:
        while not self._stop.is_set():
            data = port.read(max(1, port.in_waiting))
            if not data:
                continue
            self.bytes_in += len(data)
            for frame in self.splitter.feed(data):
                self._on_frame(frame)
