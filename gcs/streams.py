"""The telemetry a show needs from every vehicle: asked for by MESSAGE_INTERVAL, and checked.

Stock ArduPilot streams nothing a GCS has not asked for (its SRn_* rates default to 0 over SITL and
most radios), so the ground station asks for each message it relies on with
MAV_CMD_SET_MESSAGE_INTERVAL, measures the rate that actually arrives and refuses a vehicle whose rate
is below what the flight needs, naming the stream. When nothing comes back at all, the likely cause is
named too: MAVLink 2 signing (a vehicle that signs ignores an unkeyed GCS; a keyed GCS drops what is
unsigned or signed with another key).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.links import CommandResult, Fleet, Link


@dataclass(frozen=True)
class Stream:
    """One message the GCS asks for: the rate asked, the least it accepts, and what it is for."""

    name: str
    msg_id: int
    hz: float
    need_hz: float
    why: str
    #: False: used when it comes, never refused for (an autopilot may not have it)
    required: bool = True


def show_streams(telemetry_hz: float) -> tuple[Stream, ...]:
    """The streams a show flight relies on; positions at ``telemetry_hz`` (need: half of it)."""
    m = mavlink
    return (
        Stream("LOCAL_POSITION_NED", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, telemetry_hz, telemetry_hz / 2,
               "position for the setpoints and the drift checks"),
        Stream("SYS_STATUS", m.MAVLINK_MSG_ID_SYS_STATUS, 1.0, 0.4, "battery and pre-arm state"),
        Stream("GPS_RAW_INT", m.MAVLINK_MSG_ID_GPS_RAW_INT, 1.0, 0.4, "GPS fix"),
        Stream("HOME_POSITION", m.MAVLINK_MSG_ID_HOME_POSITION, 0.5, 0.0, "the vehicle's home"),
        Stream("GPS_GLOBAL_ORIGIN", m.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0.5, 0.0, "the EKF origin (local frame zero)"),
        Stream("EXTENDED_SYS_STATE", m.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1.0, 0.4, "landed state", required=False),
    )


#: a vehicle whose streams have not begun is asked again this often while the pre-flight waits, s
REASK_S = 5.0


class StreamRequests:
    """Asks every vehicle for ``streams`` and remembers how each vehicle answered."""

    def __init__(self, fleet: Fleet, streams: tuple[Stream, ...], speedup: float = 1.0) -> None:
        self.fleet, self.streams = fleet, streams
        #: rates are judged per second of the vehicles' time where they run slower than real time (a
        #: simulated fleet at ``speedup`` < 1: 10 Hz at 0.25x arrives as 2.5 Hz of wall time); a faster
        #: fleet is judged per wall second, as a real one
        self.rate_scale = min(1.0, speedup)
        #: (sysid, stream name) -> the ACK's result name when the vehicle refused the interval
        self.refused: dict[tuple[int, str], str] = {}
        self.asked_wall_s = math.inf
        #: sysid -> when its requests went out (later than ``asked_wall_s`` for a vehicle that connected late)
        self.asked_at: dict[int, float] = {}
        #: sysid -> when its requests last went out, and whether that round is through (every ACK in)
        self._last_ask: dict[int, float] = {}
        self._round_done: dict[int, bool] = {}
        #: sysid -> rounds asked again (a vehicle that was asked during its boot)
        self.reasked: dict[int, int] = {}

    def send(self) -> None:
        """SET_MESSAGE_INTERVAL for every stream, and REQUEST_MESSAGE for the home and the origin (each
        retried by the fleet until acknowledged). A vehicle that cannot be reached yet (``udpin:`` /
        ``tcpin:`` before it has sent or connected, as ArduPilot's tcpclient: connecting at its boot) is
        asked once it can be: :meth:`ask_reachable`, called while waiting."""
        self.asked_wall_s = time.monotonic()
        self.ask_reachable()

    def ask_reachable(self) -> None:
        """Ask every vehicle not asked yet whose link can now carry the requests; ask again, every
        ``REASK_S``, one whose asked streams have not begun although it answered them: ArduPilot 4.5.7
        acknowledges a SET_MESSAGE_INTERVAL at its boot and then forgets it (its intervals are set from
        the stream rates once booted), which is when a ``tcpin:`` vehicle connects (a GCS's requests
        in the first second after the connection: ACCEPTED, and no LOCAL_POSITION_NED, SYS_STATUS or
        GPS_RAW_INT in the next 55 s; asked again, they began at once)."""
        now = time.monotonic()
        for link in self.fleet.links:
            sysid = link.sysid
            if sysid not in self.asked_at:
                if link.transport.can_send():
                    self.asked_at[sysid] = now
                    self._round(link, now)
            elif (self._round_done.get(sysid) and now - self._last_ask[sysid] >= REASK_S
                  and self._missing(link)):
                self.reasked[sysid] = self.reasked.get(sysid, 0) + 1
                self._round(link, now)

    def _round(self, link: Link, now: float) -> None:
        self._last_ask[link.sysid] = now
        self._round_done[link.sysid] = False
        self._ask(link, 0)

    def _missing(self, link: Link) -> bool:
        """Whether a required stream the vehicle did not refuse has not come at all."""
        return any(s.required and s.need_hz > 0 and not link.state.arrivals.get(s.name)
                   and self.refused.get((link.sysid, s.name), "no answer") == "no answer" for s in self.streams)

    def _ask(self, link: Link, k: int) -> None:
        # one SET_MESSAGE_INTERVAL in flight per vehicle (an ACK names only the command): chain them
        if k >= len(self.streams):
            for name in ("HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
                msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
                self.fleet.send_command(link.sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, (msg_id,))
            self._round_done[link.sysid] = True
            return
        s = self.streams[k]

        def done(r: CommandResult, s: Stream = s) -> None:
            if not r.ok:
                self.refused[(link.sysid, s.name)] = "no answer" if r.result is None else str(r.error).rsplit(": ", 1)[-1]
            else:
                self.refused.pop((link.sysid, s.name), None)  # answered when asked again
            self._ask(link, k + 1)

        self.fleet.send_command(link.sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (s.msg_id, 1e6 / s.hz), done=done)

    def measure_s(self) -> float:
        """Wall seconds of arrivals a rate is measured over: long enough for two messages of the slowest stream
        (of the vehicles' time: longer for a fleet slower than real time)."""
        return max(2.0 / s.need_hz for s in self.streams if s.need_hz > 0) / self.rate_scale

    def measurable_at(self, link: Link) -> float:
        """Wall time from which ``link``'s rates can be judged: ``measure_s`` after the later of the
        request and the first arrival of its slowest-starting required stream (an autopilot may start a
        stream only later, as ArduPilot starts LOCAL_POSITION_NED once its EKF has a position)."""
        start = self.asked_at.get(link.sysid, math.inf)
        for s in self.streams:
            if s.required and s.need_hz > 0:
                times = link.state.arrivals.get(s.name)
                first = next((t for t in times or () if t >= start), None)
                if first is None:
                    return math.inf
                start = max(start, first)
        return start + self.measure_s()

    def wait_measurable(self, timeout_s: float) -> None:
        """Keep polling until every vehicle's rates can be measured (``measurable_at``), or ``measure_s``
        after asking where a stream has not come at all, or ``timeout_s``, whichever is first."""
        cap = time.monotonic() + timeout_s
        floor = self.asked_wall_s + self.measure_s()

        def done() -> bool:
            self.ask_reachable()
            now = time.monotonic()
            return now >= floor and all(now >= self.measurable_at(lk) or not self._any_since_asked(lk)
                                        for lk in self.fleet.links)

        self.fleet.wait(done, max(0.0, cap - time.monotonic()))

    def _any_since_asked(self, link: Link) -> bool:
        """Whether any asked required stream has begun on ``link`` (else waiting longer would not help)."""
        start = self.asked_at.get(link.sysid, math.inf)
        return any(t >= start for s in self.streams if s.required and s.need_hz > 0
                   for t in link.state.arrivals.get(s.name, ()))


def rate_hz(link: Link, name: str, window_s: float, now_wall_s: float | None = None) -> float:
    """Messages of type ``name`` per wall second over the last ``window_s``."""
    now = time.monotonic() if now_wall_s is None else now_wall_s
    times = link.state.arrivals.get(name, ())
    return sum(1 for t in times if now - t <= window_s) / window_s


def silence_cause(link: Link) -> str:
    """Why a vehicle may send nothing we can use: signing, if the link saw signs of it; '' otherwise."""
    st = link.state
    if not link.keyed and st.signed_heard:
        return ("its frames are signed (MAVLink 2 signing) and it ignores unsigned commands: "
                "give the fleet's key with --signing-key")
    if link.keyed and st.bad_signature and st.heartbeat_wall_s == -math.inf:
        return (f"{st.bad_signature} frame(s) dropped as unsigned or signed with another key: "
                "is it set up with this --signing-key?")
    return ""


def stream_problems(req: StreamRequests, link: Link, now_wall_s: float | None = None) -> tuple[list[str], list[str]]:
    """(problems, warnings) of one vehicle's streams: each required stream slower than it needs."""
    problems: list[str] = []
    warnings: list[str] = []
    window = req.measure_s()
    for s in req.streams:
        got = rate_hz(link, s.name, window, now_wall_s) / req.rate_scale
        heard = bool(link.state.arrivals.get(s.name))
        short = (got < s.need_hz) if s.need_hz > 0 else not heard
        if not short:
            continue
        refused = req.refused.get((link.sysid, s.name))
        text = (f"{s.name} at {got:.1f} Hz, needs {s.need_hz:g} Hz ({s.why}; asked {s.hz:g} Hz"
                if s.need_hz > 0 else f"no {s.name} ({s.why}")
        text += f"; SET_MESSAGE_INTERVAL {refused})" if refused else ")"
        (problems if s.required else warnings).append(text)
    cause = silence_cause(link)
    if problems and cause:
        problems.insert(0, cause)
    return problems, warnings
