"""An SCPI power supply on a TCP socket (``TCPIP::127.0.0.1::PORT::SOCKET``), in three dialects.

The generic SCPI set, the Rigol DP800's (``:SOUR1:VOLT``, ``:MEAS:CURR? CH1``, ``:OUTP CH1,ON``) and
the Keysight E36xx's (``VOLT 1.5,(@1)``, ``MEAS:CURR? (@1)``) are all understood, whichever the
driver speaks, with each channel's over-voltage and over-current protection (``VOLT:PROT``, ``CURR:PROT``, their
``:STAT``, ``:TRIP?`` and ``:CLE``): past a level the output goes off and the trip latches, as a supply's does.
``*IDN?``, ``*CLS``, ``*RST`` and ``SYST:ERR?``: an unknown command queues
``-113,"Undefined header"``, a value out of range ``-222,"Data out of range"``.

Transport faults (``faults``): ``drop`` closes every open connection now; ``refuse`` closes and
refuses new ones; ``mute`` keeps connections open and answers nothing.
"""

from __future__ import annotations

import logging
import re
import socket
import socketserver
import threading
from collections import deque
from dataclasses import dataclass
from typing import Mapping, Protocol

from smasense.emulate.loopback import LoopbackServer

log = logging.getLogger(__name__)

NUM = r"(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
CH = r"(?:\s*,?\s*\(@(?P<at>\d)\)|\s*,?\s*CH(?P<ch>\d))?"
SRC = r"(?:SOUR(?:CE)?(?P<src>\d)?:)?"
# (pattern, action); actions: set_v, set_i, set_out, get_v, get_i, get_out, meas_v, meas_i and the protection's
# set_prot, get_prot, set_prot_on, get_prot_on, get_trip, clear_prot. The channel is
# the SOURce suffix, CHn or (@n), whichever the dialect puts (channel 1 when none)
COMMANDS = [
    (rf"^:?{SRC}VOLT(?:AGE)?(?::LEV(?:EL)?)?\s+{NUM}{CH}$", "set_v"),
    (rf"^:?{SRC}CURR(?:ENT)?(?::LEV(?:EL)?)?\s+{NUM}{CH}$", "set_i"),
    (rf"^:?{SRC}VOLT(?:AGE)?\?{CH}$", "get_v"),
    (rf"^:?{SRC}CURR(?:ENT)?\?{CH}$", "get_i"),
    (
        r"^:?OUTP(?:UT)?(?::STAT(?:E)?)?\s+(?:CH(?P<ch>\d)\s*,\s*)?(?P<on>ON|OFF|1|0)(?:\s*,\s*\(@(?P<at>\d)\))?$",
        "set_out",
    ),
    (r"^:?OUTP(?:UT)?(?::STAT(?:E)?)?\?(?:\s*CH(?P<ch>\d)|\s*\(@(?P<at>\d)\))?$", "get_out"),
    (rf"^:?MEAS(?:URE)?(?::SCAL(?:AR)?)?:VOLT(?:AGE)?(?::DC)?\?{CH}$", "meas_v"),
    (rf"^:?MEAS(?:URE)?(?::SCAL(?:AR)?)?:CURR(?:ENT)?(?::DC)?\?{CH}$", "meas_i"),
    # the supply's own protection: (VOLT|CURR):PROT[:LEV] level, :STAT on/off, :TRIP? latched, :CLE clear
    (rf"^:?{SRC}(?P<q>VOLT|CURR)(?:AGE|ENT)?:PROT(?:ECTION)?(?::LEV(?:EL)?)?\s+{NUM}{CH}$", "set_prot"),
    (rf"^:?{SRC}(?P<q>VOLT|CURR)(?:AGE|ENT)?:PROT(?:ECTION)?(?::LEV(?:EL)?)?\?{CH}$", "get_prot"),
    (rf"^:?{SRC}(?P<q>VOLT|CURR)(?:AGE|ENT)?:PROT(?:ECTION)?:STAT(?:E)?\s+(?P<on>ON|OFF|1|0){CH}$", "set_prot_on"),
    (rf"^:?{SRC}(?P<q>VOLT|CURR)(?:AGE|ENT)?:PROT(?:ECTION)?:STAT(?:E)?\?{CH}$", "get_prot_on"),
    (rf"^:?{SRC}(?P<q>VOLT|CURR)(?:AGE|ENT)?:PROT(?:ECTION)?:TRIP(?:PED)?\?{CH}$", "get_trip"),
    (rf"^:?{SRC}(?P<q>VOLT|CURR|OUTP)(?:AGE|ENT|UT)?:PROT(?:ECTION)?:CLE(?:AR)?{CH}$", "clear_prot"),
]
COMPILED = [(re.compile(p, re.IGNORECASE), a) for p, a in COMMANDS]


@dataclass
class Protection:
    """One channel's over-voltage and over-current protection, on at reset as on the supplies whose commands
    the emulator speaks; ``tripped`` latches ``"ovp"`` or ``"ocp"`` until cleared."""

    ovp_V: float
    ocp_A: float
    ovp_on: bool = True
    ocp_on: bool = True
    tripped: str | None = None


@dataclass
class ScpiFaults:
    drop: bool = False          # one-shot: close every connection now
    refuse: bool = False        # close connections and refuse new ones until cleared
    mute: bool = False          # accept and read, answer nothing


class Channel(Protocol):
    """One output of the supply: what :class:`~smasense.emulate.limb.EmulatedChannel` offers."""

    voltage_set_V: float
    current_limit_A: float
    output_on: bool

    @property
    def V_max_V(self) -> float: ...

    def set_output(self, *, voltage_V: float | None = None, on: bool | None = None) -> None: ...
    def measured(self, fresh: bool = True) -> tuple[float, float]: ...


class ScpiInstrument:
    """The supply's state machine: one command line in, a reply line (or nothing) out."""

    IDN = "SMASENSE,EMU-PSU,0,1.0"

    def __init__(self, channels: Mapping[int, Channel], I_max_A: float = 5.0) -> None:
        """One output per channel number, from 1 (a supply of one channel: a one-coil rig)."""
        self.channels = channels
        self.I_max_A = I_max_A
        self.errors: deque[str] = deque(maxlen=20)
        self.commands = 0
        self.log: deque[str] = deque(maxlen=200)       # the latest lines received, for a test to read
        self.trips = 0
        self.protection = {k: self._reset_protection(c) for k, c in channels.items()}

    def _reset_protection(self, channel: Channel) -> Protection:
        return Protection(ovp_V=round(channel.V_max_V * 1.1, 3), ocp_A=self.I_max_A)

    def handle(self, line: str) -> str | None:
        self.commands += 1
        self.log.append(line)
        text = line.strip()
        if not text:
            return None
        upper = text.upper()
        if upper == "*IDN?":
            return self.IDN
        if upper in ("*CLS",):
            self.errors.clear()
            return None
        if upper == "*RST":
            for k, channel in self.channels.items():
                channel.set_output(voltage_V=0.0, on=False)
                self.protection[k] = self._reset_protection(channel)
            return None
        if upper in ("SYST:ERR?", "SYSTEM:ERROR?", ":SYST:ERR?", "SYST:ERR:NEXT?"):
            return self.errors.popleft() if self.errors else '0,"No error"'
        for pattern, action in COMPILED:
            m = pattern.match(text)
            if m:
                return self._do(action, m)
        self.errors.append('-113,"Undefined header"')
        return None

    def _do(self, action: str, m: re.Match) -> str | None:
        groups = m.groupdict()
        number = next((int(groups[k]) for k in ("src", "at", "ch") if groups.get(k)), min(self.channels))
        channel = self.channels.get(number)
        if channel is None:
            self.errors.append('-114,"Header suffix out of range"')
            return None
        prot = self.protection[number]
        if action.endswith("prot") or action.endswith("prot_on") or action == "get_trip":
            return self._protection(action, m, channel, prot)
        if action in ("set_v", "set_i"):
            value = float(m.group("num"))
            hi = channel.V_max_V if action == "set_v" else self.I_max_A
            if not 0.0 <= value <= hi:
                self.errors.append('-222,"Data out of range"')
                return None
            if action == "set_v":
                channel.set_output(voltage_V=value)
                self._guard(channel, prot)
            else:
                channel.current_limit_A = value
            return None
        if action == "set_out":
            on = m.group("on").upper() in ("ON", "1")
            if on and prot.tripped:                # latched: the output stays off until the trip is cleared
                self.errors.append('-221,"Settings conflict; protection tripped"')
                return None
            channel.set_output(on=on)
            self._guard(channel, prot)
            return None
        if action == "get_v":
            return f"{channel.voltage_set_V:.4f}"
        if action == "get_i":
            return f"{channel.current_limit_A:.4f}"
        if action == "get_out":
            return "1" if channel.output_on else "0"
        V, i = channel.measured(fresh=action == "meas_v")
        if self._guard(channel, prot, i):
            V, i = channel.measured(fresh=True)
        return f"{V:.4f}" if action == "meas_v" else f"{i:.5f}"

    def _guard(self, channel: Channel, prot: Protection, current_A: float | None = None) -> bool:
        """Trip like a supply: the output off and the cause latched, when the programmed voltage passes the
        over-voltage level or the current passes the over-current level. True if it tripped now. (A real
        supply watches continuously; the emulator at each command, and the driver sends several per tick.)"""
        if not channel.output_on or prot.tripped:
            return False
        if prot.ovp_on and channel.voltage_set_V > prot.ovp_V:
            prot.tripped = "ovp"
        elif prot.ocp_on and current_A is not None and current_A > prot.ocp_A:
            prot.tripped = "ocp"
        else:
            return False
        self.trips += 1
        channel.set_output(on=False)
        log.warning("emulated supply: %s tripped, output off", prot.tripped)
        return True

    def _protection(self, action: str, m: re.Match, channel: Channel, prot: Protection) -> str | None:
        volt = m.group("q").upper() == "VOLT"
        if action == "set_prot":
            value = float(m.group("num"))
            if not 0.0 < value <= (channel.V_max_V * 1.1 if volt else self.I_max_A * 1.1):
                self.errors.append('-222,"Data out of range"')
                return None
            if volt:
                prot.ovp_V = value
            else:
                prot.ocp_A = value
            self._guard(channel, prot)
            return None
        if action == "get_prot":
            return f"{prot.ovp_V if volt else prot.ocp_A:.4f}"
        if action == "set_prot_on":
            on = m.group("on").upper() in ("ON", "1")
            if volt:
                prot.ovp_on = on
            else:
                prot.ocp_on = on
            return None
        if action == "get_prot_on":
            return "1" if (prot.ovp_on if volt else prot.ocp_on) else "0"
        if action == "get_trip":
            return "1" if prot.tripped == ("ovp" if volt else "ocp") else "0"
        prot.tripped = None                        # clear_prot: the output stays off until switched on
        return None


class ScpiServer:
    """The instrument on a loopback TCP port, one thread per connection."""

    def __init__(self, instrument: ScpiInstrument, port: int = 0) -> None:
        self.instrument = instrument
        self.faults = ScpiFaults()
        self._conns: set[socket.socket] = set()
        self._lock = threading.Lock()
        self.connections = 0
        outer = self

        class Handler(socketserver.StreamRequestHandler):
            def handle(self) -> None:
                if outer.faults.refuse:
                    return
                self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                with outer._lock:
                    outer._conns.add(self.connection)
                    outer.connections += 1
                try:
                    for raw in self.rfile:
                        if outer.faults.refuse:
                            return
                        reply = None if outer.faults.mute else outer.instrument.handle(raw.decode(errors="replace"))
                        if reply is not None:
                            self.wfile.write(reply.encode() + b"\n")
                except OSError as exc:             # the client went away (or drop_connections cut it)
                    log.debug("emulated instrument connection closed: %s", exc)
                finally:
                    with outer._lock:
                        outer._conns.discard(self.connection)

        self._loop = LoopbackServer(socketserver.ThreadingTCPServer, Handler, "emulate-scpi", port)
        self.port = self._loop.port

    @property
    def resource(self) -> str:
        return f"TCPIP::127.0.0.1::{self.port}::SOCKET"

    def start(self) -> "ScpiServer":
        self._loop.start()
        return self

    def set_faults(self, *, drop: bool | None = None, refuse: bool | None = None, mute: bool | None = None) -> dict:
        if mute is not None:
            self.faults.mute = mute
        if refuse is not None:
            self.faults.refuse = refuse
        if drop or refuse:
            self.drop_connections()
        return {"refuse": self.faults.refuse, "mute": self.faults.mute}

    def drop_connections(self) -> None:
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:                        # already closed by its client: nothing left to cut
                continue

    def close(self) -> None:
        self.drop_connections()
        self._loop.close()
