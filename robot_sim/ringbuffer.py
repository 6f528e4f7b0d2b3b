"""The shared-memory ring buffer between the trajectory producer and the joint controllers.

Paper section IV.A, Fig. 3: "The shared memory is a buffer between the
applications and the joint controller, implemented as a ring buffer data
structure ... The USP reads, at the sampling rate, these points from the
ring buffer, using them as references for the joint controllers."

Semantics of a real-time single-producer / single-consumer buffer:

* FIFO, fixed capacity, preallocated storage (no allocation per sample).
* Overrun (producer too fast): a write to a full buffer is *rejected* with
  :attr:`WriteStatus.FULL` and nothing unread is ever overwritten; with a
  timeout the write blocks until the consumer frees a slot or the timeout
  expires. The producer keeps the sample and retries.
* Underrun (consumer finds no reference): :meth:`RingBuffer.read` returns the
  last reference again, with zero velocity and acceleration (hold
  position), and :attr:`ReadStatus.UNDERRUN`, counted in ``underruns``.
  After the end-of-trajectory marker (``Reference.last``) has been read, an
  empty buffer is :attr:`ReadStatus.IDLE` instead: holding the final point
  is the intended behaviour, not a fault.

Thread safety: indices are only advanced under a lock and a condition
variable wakes a blocked producer, so the producer and consumer may live in
different threads (the driver process).
"""

from __future__ import annotations

import enum
import threading

import numpy as np

from robot_sim.errors import RobotSimError
from robot_sim.trajectory import Reference


class WriteStatus(enum.Enum):
    """Outcome of a producer write."""

    OK = "ok"
    FULL = "full"


class ReadStatus(enum.Enum):
    """Outcome of a controller read."""

    OK = "ok"
    UNDERRUN = "underrun"
    IDLE = "idle"


class RingBuffer:
    """Fixed-capacity FIFO of joint references.

    Args:
        n_joints: Length of each reference vector.
        capacity: Number of references the buffer holds.
        q_hold_rad: Reference held before anything was written (the
            configuration the robot starts in).
    """

    def __init__(self, n_joints: int, capacity: int, q_hold_rad: np.ndarray | None = None) -> None:
        if capacity < 1:
            raise RobotSimError("capacity", f"must be at least 1, got {capacity}")
        if n_joints < 1:
            raise RobotSimError("n_joints", f"must be at least 1, got {n_joints}")
        self.n_joints = n_joints
        self.capacity = capacity
        # Rows hold q, qd, qdd and the end marker in one preallocated block.
        self._data = np.zeros((capacity, 3 * n_joints + 1))
        self._head = 0  # total references written
        self._tail = 0  # total references read
        self._lock = threading.Lock()
        self._not_full = threading.Condition(self._lock)
        hold = np.zeros(n_joints) if q_hold_rad is None else np.array(q_hold_rad, dtype=float)
        if hold.shape != (n_joints,):
            raise RobotSimError("q_hold_rad", f"expected shape ({n_joints},), got {hold.shape}")
        self._hold = hold
        self._idle = True
        self.underruns = 0
        self.rejected_writes = 0

    def __len__(self) -> int:
        return self._head - self._tail

    @property
    def free(self) -> int:
        """Number of slots the producer may still fill."""
        return self.capacity - len(self)

    def write(self, ref: Reference, timeout_s: float = 0.0) -> WriteStatus:
        """Append one reference; never overwrites unread data.

        Args:
            ref: The sample.
            timeout_s: 0 rejects at once when full; > 0 blocks up to that
                long for a free slot; None blocks indefinitely.

        Returns:
            :attr:`WriteStatus.OK` or :attr:`WriteStatus.FULL` (rejected).
        """
        n = self.n_joints
        with self._not_full:
            if self._head - self._tail >= self.capacity:
                if timeout_s == 0.0:
                    self.rejected_writes += 1
                    return WriteStatus.FULL
                ok = self._not_full.wait_for(
                    lambda: self._head - self._tail < self.capacity, timeout=timeout_s
                )
                if not ok:
                    self.rejected_writes += 1
                    return WriteStatus.FULL
            row = self._data[self._head % self.capacity]
            row[:n] = ref.q_rad
            row[n : 2 * n] = ref.qd_rad_s
            row[2 * n : 3 * n] = ref.qdd_rad_s2
            row[3 * n] = 1.0 if ref.last else 0.0
            self._head += 1
            self._idle = False
        return WriteStatus.OK

    def read(self) -> tuple[Reference, ReadStatus]:
        """Take the oldest reference, or hold the last one when empty.

        Returns:
            (reference, status); on UNDERRUN/IDLE the reference is the held
            position with zero velocity and acceleration.
        """
        n = self.n_joints
        with self._not_full:
            if self._head == self._tail:
                z = np.zeros(n)
                if self._idle:
                    return Reference(self._hold.copy(), z, z.copy(), last=True), ReadStatus.IDLE
                self.underruns += 1
                return Reference(self._hold.copy(), z, z.copy(), last=False), ReadStatus.UNDERRUN
            row = self._data[self._tail % self.capacity].copy()
            self._tail += 1
            self._not_full.notify()
        last = bool(row[3 * n])
        self._hold = row[:n].copy()
        self._idle = last
        ref = Reference(row[:n], row[n : 2 * n], row[2 * n : 3 * n], last=last)
        return ref, ReadStatus.OK

    def clear(self, q_hold_rad: np.ndarray | None = None) -> int:
        """Drop all unread references (e.g. on an abort); returns how many."""
        with self._not_full:
            dropped = self._head - self._tail
            self._tail = self._head
            if q_hold_rad is not None:
                self._hold = np.array(q_hold_rad, dtype=float)
            self._idle = True
            self._not_full.notify_all()
        return dropped
