"""The firmware and its simavr harness: build them, and drive `robotsim` in lock-step.

`robotsim` (firmware/sim/robotsim.c) takes one command a line on stdin and
answers exactly one line. `RobotSim.script` writes a whole batch of commands
before reading any reply, so several robots' simulators run side by side on
the machine's cores while the caller waits on them in turn.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import shutil
import signal
import subprocess
import termios
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from agents import const
from gateway import payload as pl

ROOT: Final = Path(__file__).resolve().parents[1]
FIRMWARE: Final = ROOT / "firmware"
REPLY_TIMEOUT: Final = 20.0  # s wall: a harness reply slower than this means it hung
APT_PACKAGES: Final = "gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config"
TOOLCHAIN_HINT: Final = f"run `make toolchain` (apt: {APT_PACKAGES})"
# Sensor pins of the firmware (firmware/main.c), active low.
SENSOR_PINS: Final = {const.SENSOR_LEFT: "C0", const.SENSOR_FRONT: "C1", const.SENSOR_RIGHT: "C2"}
HANG_SYMBOL: Final = "__stop_program"  # avr-libc's endless loop after main: a hung main loop


class BuildError(RuntimeError):
    """The toolchain is missing or make failed; the message says what to do."""


def check_toolchain() -> None:
    missing = [tool for tool in ("avr-gcc", "avr-objcopy", "avr-size", "avr-nm", "gcc", "make", "pkg-config")
               if shutil.which(tool) is None]
    if missing:
        raise BuildError(f"firmware toolchain missing {missing}: {TOOLCHAIN_HINT}")
    for header in ("/usr/include/simavr/sim_avr.h", "/usr/include/simavr/parts/uart_pty.h",
                   "/usr/include/simavr/avr/avr_mcu_section.h"):
        if not Path(header).exists():
            raise BuildError(f"simavr header {header} missing: {TOOLCHAIN_HINT}")
    if subprocess.run(["pkg-config", "--exists", "simavr", "simavrparts"], check=False).returncode:
        raise BuildError(f"pkg-config knows no simavr/simavrparts: {TOOLCHAIN_HINT}")


def make(*args: str) -> str:
    proc = subprocess.run(["make", "--no-print-directory", *args], check=False, capture_output=True, text=True)
    if proc.returncode:
        raise BuildError(f"make {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout


def build_robot(out: Path, robot_id: int, baud: int = 38400) -> Path:
    """The firmware ELF for one robot id (make -C firmware ROBOT_ID=...); make skips it when current."""
    build = out / f"robot{robot_id}-{baud}"
    make("-C", str(FIRMWARE), f"BUILD={build}", f"ROBOT_ID={robot_id}", f"BAUD={baud}")
    return build / "robot.elf"


def build_harness(out: Path) -> Path:
    make("-C", str(FIRMWARE / "sim"), f"BUILD={out / 'sim'}")
    return out / "sim" / "robotsim"


def symbol(elf: Path, name: str) -> int:
    """A symbol's flash byte address, read with avr-nm."""
    out = subprocess.run(["avr-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise BuildError(f"{elf} has no symbol {name}")


@dataclass(frozen=True)
class Motors:
    left_duty: int
    left_reverse: bool
    right_duty: int
    right_reverse: bool
    left_on: bool  # compare output connected
    right_on: bool

    @property
    def still(self) -> bool:
        return self.left_duty == 0 and self.right_duty == 0

    def speeds(self) -> tuple[float, float]:
        """Wheel speeds in cm/s by the firmware README's calibration: duty 255 = V_MAX forward."""
        return (duty_to_speed(self.left_duty, self.left_reverse), duty_to_speed(self.right_duty, self.right_reverse))


def duty_to_speed(duty: int, reverse: bool) -> float:
    v = duty / pl.PWM_MAX * pl.V_MAX_MM_S * pl.SPEED_UNIT
    return -v if reverse else v


def parse_motors(words: Sequence[str]) -> Motors:
    v = [int(x) for x in words]
    return Motors(v[0], bool(v[1]), v[2], bool(v[3]), bool(v[4]), bool(v[5]))


class RobotSim:
    """One robotsim process; every call waits for its reply line with a deadline."""

    def __init__(self, robotsim: Path, elf: Path, *extra: str) -> None:
        self.proc = subprocess.Popen([str(robotsim), *extra, str(elf)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        assert self.proc.stdin and self.proc.stdout
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.proc.stdout, selectors.EVENT_READ)
        self._buf = b""
        self.uart_out = b""  # everything the robot sent, unparsed
        self.now_ns = 0

    def readline(self, timeout: float = REPLY_TIMEOUT) -> str:
        assert self.proc.stdout
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            if not self._sel.select(timeout):
                raise TimeoutError("robotsim did not answer")
            chunk = os.read(fd, 65536)
            if not chunk:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise RuntimeError(f"robotsim exited: {err}")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode()

    def open_pty(self) -> int:
        """In --pty mode: the raw, flushed fd of the pty robotsim announces first."""
        line = self.readline().split()
        assert line[0] == "pty", line
        fd = os.open(line[1], os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        termios.tcflush(fd, termios.TCIOFLUSH)
        return fd

    def send(self, lines: Sequence[str]) -> None:
        """Write commands without waiting; `replies` reads their answers in order."""
        assert self.proc.stdin
        self.proc.stdin.write("".join(line + "\n" for line in lines).encode())
        self.proc.stdin.flush()

    def replies(self, lines: Sequence[str]) -> list[list[str]]:
        out = []
        for line in lines:
            reply = self.readline().split()
            if not reply or reply[0] != "ok":
                raise RuntimeError(f"robotsim: {line!r} -> {' '.join(reply)}")
            out.append(reply[1:])
            if line.startswith("run "):
                self._ran(reply[1:])
        return out

    def script(self, lines: Sequence[str]) -> list[list[str]]:
        self.send(lines)
        return self.replies(lines)

    def cmd(self, line: str) -> list[str]:
        return self.script([line])[0]

    def _ran(self, words: list[str]) -> bytes:
        self.now_ns = int(words[0])
        new = b"" if words[1] == "-" else bytes.fromhex(words[1])
        self.uart_out += new
        return new

    def uart(self, data: bytes) -> None:
        self.script([uart_line(data[k : k + 2048]) for k in range(0, len(data), 2048)])

    def run(self, us: float) -> bytes:
        before = len(self.uart_out)
        self.cmd(f"run {us}")
        return self.uart_out[before:]

    def motors(self) -> Motors:
        return parse_motors(self.cmd("motors"))

    def set_sensors(self, bits: int) -> None:
        self.script(sensor_lines(bits))

    def resets(self) -> int:
        return int(self.cmd("resets")[0])

    def cpu_seconds(self) -> float:
        """CPU time the simulator has used so far (user + system), from /proc."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return 0.0
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def run_until(self, cond: Callable[[], bool], limit_us: float, step_us: float = 100.0) -> bool:
        """Advance in steps until cond() holds; False if limit_us of sim time passed first."""
        t_end = self.now_ns + limit_us * 1000
        while self.now_ns < t_end:
            self.run(step_us)
            if cond():
                return True
        return False

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                assert self.proc.stdin
                with contextlib.suppress(BrokenPipeError, OSError):
                    self.proc.stdin.write(b"quit\n")
                    self.proc.stdin.flush()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.proc.wait(timeout=2)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            self._sel.close()
            for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                if f:
                    with contextlib.suppress(OSError):
                        f.close()


def uart_line(data: bytes) -> str:
    return "uart " + data.hex()


def sensor_lines(bits: int) -> list[str]:
    return [f"pin {pin} {0 if bits & bit else 1}" for bit, pin in SENSOR_PINS.items()]  # active low
