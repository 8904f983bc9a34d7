"""Applicator drivers behind one interface: a simulated one and a serial relay board.

:class:`SimulatedApplicator` is the physics, independent of the controller's own
prediction: it follows the truck's actual motion and records where material lands
(report §3.3: zero-velocity material lands under the applicator ``delay_s`` after the
command; a conventional spinner's keeps the truck's speed while it falls ``sqrt(2h/g)``).

:class:`SerialRelayApplicator` drives a relay board over RS-232 / USB serial (pyserial).
Line protocol, ASCII, one command per line, ``\\n`` terminated::

    agent -> board   ON <reason>       relay closed (reason: friction|gis|lookahead|manual)
                     OFF <reason>      relay open
    board -> agent   OK ON | OK OFF    acknowledgement of the relay state

The agent repeats the current command every ``keepalive_s`` (0.5 s). The board must open
the relay when it has heard nothing for 2 s, so a crashed agent or a cut cable can never
leave the applicator stuck on; the agent reports the board unhealthy when no
acknowledgement came for ``2 * keepalive_s``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import serial

from domain.landing import LandingModel
from domain.vocabulary import ApplicatorReason

log = logging.getLogger(__name__)


class Applicator(Protocol):
    """What the runtime drives: a command on every change, a tick on every loop."""

    def command(self, on: bool, reason: ApplicatorReason, t: float) -> None: ...

    def tick(self, t: float, s_m: float, speed_mps: float) -> None: ...

    @property
    def healthy(self) -> bool: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class LandedStretch:
    """Road stretch ``[start_m, end_m]`` (wheel odometer coordinate) that got material."""

    start_m: float
    end_m: float
    reason: ApplicatorReason


class SimulatedApplicator:
    """Records where material lands, following the truck's real motion after each command."""

    def __init__(self, model: LandingModel) -> None:
        self.model = model
        self._commands: list[tuple[float, bool, ApplicatorReason]] = []
        self._applied = 0  # commands whose material has reached the road
        self._prev: tuple[float, float, float] | None = None
        self._open: tuple[float, ApplicatorReason] | None = None
        self._front_m = 0.0
        self.stretches: list[LandedStretch] = []

    @property
    def healthy(self) -> bool:
        return True

    def command(self, on: bool, reason: ApplicatorReason, t: float) -> None:
        self._commands.append((t, on, reason))

    def _land(self, s_m: float, speed_mps: float) -> float:
        return s_m - self.model.wheel_to_applicator_m + self.model.throw_m(speed_mps)

    def tick(self, t: float, s_m: float, speed_mps: float) -> None:
        """The truck is at wheel odometer ``s_m`` at ``t``: land what is due by now."""
        prev = self._prev or (t, s_m, speed_mps)
        while self._applied < len(self._commands):
            t_cmd, on, reason = self._commands[self._applied]
            t_land = t_cmd + self.model.delay_s
            if t_land > t:
                break
            w = 1.0 if t == prev[0] else max(0.0, (t_land - prev[0]) / (t - prev[0]))
            x = self._land(prev[1] + w * (s_m - prev[1]), prev[2] + w * (speed_mps - prev[2]))
            self._switch(on, reason, x)
            self._applied += 1
        if self._open is not None:
            self._front_m = max(self._front_m, self._land(s_m, speed_mps))
        self._prev = (t, s_m, speed_mps)

    def _switch(self, on: bool, reason: ApplicatorReason, x: float) -> None:
        if on and self._open is None:
            self._open, self._front_m = (x, reason), x
        elif not on and self._open is not None:
            start, why = self._open
            self.stretches.append(LandedStretch(start, max(self._front_m, x), why))
            self._open = None

    def landed(self) -> list[LandedStretch]:
        """Stretches that got material so far, the one still being laid included."""
        out = list(self.stretches)
        if self._open is not None:
            out.append(LandedStretch(self._open[0], self._front_m, self._open[1]))
        return out

    def covered_m(self, start_m: float, end_m: float) -> float:
        """Metres of ``[start_m, end_m]`` that got material."""
        return sum(max(0.0, min(end_m, s.end_m) - max(start_m, s.start_m)) for s in self.landed())

    def close(self) -> None:
        pass


class SerialRelayApplicator:
    """A relay board on a serial port; see the module docstring for the line protocol."""

    def __init__(
        self,
        port: str | serial.Serial,
        baudrate: int = 9600,
        keepalive_s: float = 0.5,
    ) -> None:
        if isinstance(port, str):
            try:
                port = serial.serial_for_url(port, baudrate=baudrate, timeout=0, write_timeout=1)
            except serial.SerialException as exc:
                raise OSError(f"applicator serial port {port}: {exc}") from exc
        self._port = port
        self.keepalive_s = keepalive_s
        self._state: tuple[bool, ApplicatorReason] = (False, ApplicatorReason.NONE)
        self._last_sent_t = -1e18
        self._last_ack_t: float | None = None
        self._first_sent_t: float | None = None
        self._now = 0.0
        self._rx = b""
        self.acked_on: bool | None = None
        self.write_errors = 0

    def _send(self, t: float) -> None:
        on, reason = self._state
        line = f"{'ON' if on else 'OFF'} {reason.value}\n".encode("ascii")
        try:
            self._port.write(line)
            self._port.flush()
        except (serial.SerialException, OSError) as exc:
            self.write_errors += 1
            log.warning("applicator serial write failed: %s", exc)
        self._last_sent_t = t
        if self._first_sent_t is None:
            self._first_sent_t = t

    def command(self, on: bool, reason: ApplicatorReason, t: float) -> None:
        self._state = (on, reason)
        self._now = max(self._now, t)
        self._send(t)

    def tick(self, t: float, s_m: float, speed_mps: float) -> None:
        self._now = max(self._now, t)
        if t - self._last_sent_t >= self.keepalive_s:
            self._send(t)
        self._read_acks(t)

    def _read_acks(self, t: float) -> None:
        try:
            waiting = self._port.in_waiting
            if waiting:
                self._rx += self._port.read(waiting)
        except (serial.SerialException, OSError) as exc:
            log.warning("applicator serial read failed: %s", exc)
            return
        *lines, self._rx = self._rx.split(b"\n")
        for raw in lines:
            text = raw.decode("ascii", "replace").strip()
            if text in ("OK ON", "OK OFF"):
                self.acked_on = text == "OK ON"
                self._last_ack_t = t
            elif text:
                log.warning("applicator board sent %r (expected OK ON / OK OFF)", text)

    @property
    def healthy(self) -> bool:
        """False when the board has not acknowledged within ``2 * keepalive_s``."""
        if self._first_sent_t is None:
            return True
        last = self._last_ack_t if self._last_ack_t is not None else self._first_sent_t
        return self._now - last <= 2 * self.keepalive_s + 1e-9

    def close(self) -> None:
        """Switch off, then close the port (the board also fails safe on silence)."""
        self._state = (False, ApplicatorReason.NONE)
        self._send(self._now)
        self._port.close()
