#!/usr/bin/env python3
"""A chapar worker written in Python, over the documented protocol (docs/protocol.md).

It walks at random, turning away from whatever its proximity sensors see, listens to the
tables its neighbours flood, and deploys in the first spot of its own colour that the tables
do not say is full. It sends no table of its own. Needs the `iceoryx2` package (0.10) from PyPI.

The launcher starts it with the environment of docs/protocol.md ("Starting"); everything else
is in this file: the services, the hello, the frame and action layouts, the table format.
"""

import ctypes
import math
import os
import random
import struct
import sys
import time

import iceoryx2 as iox2

PROTOCOL = 3
FRAME_MAGIC, HELLO_MAGIC = 0x43484652, 0x4F4C4548
HELLO_TICK, BYE_TICK = 2**64 - 1, 2**64 - 2
HEADER, AGENT_REC, MSG_REC = 32, 120, 20
WORKING, FORAGING = 2, 0
COLOR_CODE = {"black": 0, "green": 1}  # PAPER M1; the frame's ground byte is 1 + code


def die_with_parent():
    """PR_SET_PDEATHSIG: killed with the launcher, as chapar's own agents are."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    if os.getppid() != int(os.environ.get("CHAPAR_PARENT_PID", os.getppid())):
        sys.exit(1)


def varint(b, at):
    """bincode's standard varint: one byte below 251, else a tag and 2, 4 or 8 bytes."""
    tag = b[at]
    if tag < 251:
        return tag, at + 1
    size = {251: 2, 252: 4, 253: 8}.get(tag)
    if size is None:
        raise ValueError("bad varint")
    return int.from_bytes(b[at + 1 : at + 1 + size], "little"), at + 1 + size


def table_rows(b):
    """The rows of a flooded table: (color code, x, y, needed, time). Raises on garbage."""
    if len(b) < 3 or b[0] != 0xC4 or b[1] != 2:
        raise ValueError("not a chapar table")
    at = 3
    if b[2] == 1:  # a claim: its row and tick
        _, at = varint(b, at)
        _, at = varint(b, at)
    n, at = varint(b, at)
    rows = []
    for _ in range(min(n, 256)):
        at += 1  # occupied
        x, y, _z = struct.unpack_from("<fff", b, at)
        at += 12
        _capacity, at = varint(b, at)
        _deployed, at = varint(b, at)
        needed, at = varint(b, at)
        _hops, at = varint(b, at)
        time, at = varint(b, at)
        color = b[at]
        at += 1
        rows.append((color, x, y, needed, time))
    return rows


class Link:
    """This agent's ports of the run's iceoryx2 services."""

    def __init__(self):
        env = os.environ
        self.run = env["CHAPAR_RUN"]
        role, ident = env["CHAPAR_AGENT"].split(":")
        self.index = int(env["CHAPAR_INDEX"])
        if int(env.get("CHAPAR_PROTOCOL", PROTOCOL)) != PROTOCOL:
            sys.exit(f"{role}:{ident}: error: the world speaks protocol {env['CHAPAR_PROTOCOL']}, I speak {PROTOCOL}")
        cfg = iox2.config.default()
        cfg.global_cfg.prefix = iox2.FileName.new(env["CHAPAR_IOX2_PREFIX"])
        cfg.global_cfg.root_path = iox2.Path.new(env["CHAPAR_IOX2_ROOT"])
        # The world removes dead nodes itself; nobody else sweeps (docs/protocol.md).
        cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
        cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
        cfg.global_cfg.service.cleanup_dead_nodes_on_open = False
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(env["CHAPAR_AGENT"]))
            .config(cfg)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        name = lambda tail: iox2.ServiceName.new(f"chapar/{self.run}/{tail}")
        bytes_ = iox2.Slice[ctypes.c_uint8]
        self.frames = self.node.service_builder(name("frame")).publish_subscribe(bytes_).open()
        self.sub = self.frames.subscriber_builder().buffer_size(4).create()
        self.tick = self.node.service_builder(name("tick")).event().open().listener_builder().create()
        self.ack = self.node.service_builder(name("ack")).event().open().notifier_builder().create()
        actions = self.node.service_builder(name(f"action/{env['CHAPAR_AGENT']}")).publish_subscribe(bytes_).open()
        self.pub = (
            actions.publisher_builder()
            .initial_max_slice_len(8192)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .backpressure_strategy(iox2.BackpressureStrategy.DiscardData)
            .create()
        )

    def send(self, data):
        sample = self.pub.loan_slice_uninit(len(data))
        ctypes.memmove(sample.payload().as_ptr(), data, len(data))
        sample.assume_init().send()
        self.ack.notify()

    def receive(self):
        """The next frame's bytes (copied out of shared memory), or None."""
        sample = self.sub.receive()
        if sample is None:
            return None
        p = sample.payload()
        data = ctypes.string_at(p.as_ptr(), p.len())
        sample.delete()  # give the sample back at once: the world's buffer is small
        return data

    def world_publishes(self):
        """Whether the world's frame publisher exists (a hello before it would be lost)."""
        n = self.frames.dynamic_config.number_of_publishers
        return (n() if callable(n) else n) > 0

    def first_frame(self):
        """Say hello, repeated with a growing gap, until the world's first frame arrives."""
        gap, last = 0.02, None
        while True:
            if (last is None or time.monotonic() - last >= gap) and self.world_publishes():
                self.send(struct.pack("<QIHH", HELLO_TICK, HELLO_MAGIC, PROTOCOL, 0))
                gap, last = min(gap * 2, 0.32), time.monotonic()
            # Asleep until the next hello is due (frame 0's tick event wakes it): no polling.
            due = 0.02 if last is None else gap - (time.monotonic() - last)
            self.tick.timed_wait(iox2.Duration.from_millis(max(1, math.ceil(due * 1000))))
            frame = self.receive()
            if frame is not None:
                return frame

    def next_frame(self):
        """Block for the next frame; exit when the world is gone."""
        world = int(os.environ.get("CHAPAR_WORLD_PID", "0"))
        while True:
            frame = self.receive()
            if frame is not None:
                return frame
            if self.tick.timed_wait(iox2.Duration.from_millis(200)) == [] and world and not os.path.exists(f"/proc/{world}"):
                sys.exit(1)


def action(tick, left, right, status, color):
    """The 56-byte action: no message, no trip."""
    return struct.pack("<QddBBHIIBBHdd", tick, left, right, status, 0, 0, 0xFFFFFFFF, color + 1, 0, 0, 0, 0.0, 0.0)


def main():
    die_with_parent()
    color = COLOR_CODE[os.environ.get("CHAPAR_COLOR", "green")]
    link = Link()
    rng = random.Random(link.index)
    known = {}  # (color, x, y) rounded -> (time, needed), newest time wins (PAPER M3)
    working, turning, expected = False, 0, 0
    frame = link.first_frame()
    while True:
        magic, version, flags, tick, agents, _messages, entries = struct.unpack_from("<IHHQIII", frame, 0)
        if magic != FRAME_MAGIC or version != PROTOCOL:
            sys.exit(f"worker: error: a frame of protocol {version}, I speak {PROTOCOL}")
        if flags & 1:  # the run is over: say goodbye and leave
            link.send(action(BYE_TICK, 0.0, 0.0, FORAGING, color))
            return
        if tick < expected:
            frame = link.next_frame()
            continue
        expected = tick + 1
        at = HEADER + link.index * AGENT_REC
        prox = struct.unpack_from("<8d", frame, at)
        x, y = struct.unpack_from("<2d", frame, at + 64)
        ground, alive = frame[at + 96], frame[at + 97]
        if not alive:  # the world failed us
            return
        start, count = struct.unpack_from("<II", frame, at + 100)
        inbox_at = HEADER + agents * AGENT_REC
        msgs_at = inbox_at + 4 * entries
        for k in range(count):
            (m,) = struct.unpack_from("<I", frame, inbox_at + 4 * (start + k))
            _role, _, _id, off, length = struct.unpack_from("<BBHII", frame, msgs_at + m * MSG_REC)
            try:
                for c, sx, sy, needed, time in table_rows(frame[off : off + length]):
                    key = (c, round(sx, 1), round(sy, 1))
                    if time >= known.get(key, (-1, 0))[0]:
                        known[key] = (time, needed)
            except (ValueError, IndexError, struct.error):
                pass  # not a table we can read: ignored, as chapar's own agents do
        if not working and ground == color + 1:
            spot = min(
                (k for k in known if k[0] == color),
                key=lambda k: (k[1] - x) ** 2 + (k[2] - y) ** 2,
                default=None,
            )
            full = spot is not None and (spot[1] - x) ** 2 + (spot[2] - y) ** 2 < 0.04 and known[spot][1] == 0
            working = not full
        if working:
            wheels, status = (0.0, 0.0), WORKING
        else:
            status = FORAGING
            if min(prox[0], prox[1], prox[6], prox[7]) < 0.03 and turning == 0:
                turning = rng.randint(4, 12) * (1 if min(prox[0], prox[1]) <= min(prox[6], prox[7]) else -1)
            if turning:
                wheels = (-2.0, 2.0) if turning > 0 else (2.0, -2.0)
                turning -= 1 if turning > 0 else -1
            else:
                wheels = (4.0, 4.0)
        link.send(action(tick, wheels[0], wheels[1], status, color))
        frame = link.next_frame()


if __name__ == "__main__":
    main()
