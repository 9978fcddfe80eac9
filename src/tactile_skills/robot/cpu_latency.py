"""Keep the CPUs out of deep idle states while a 1 kHz loop runs (Linux PM QoS).

Between two ticks the control thread sleeps in ``readOnce`` for most of the millisecond. An idle
CPU may then enter a sleep state (on a virtual machine: halt the virtual CPU, which the host
deschedules), and the next tick starts with a wake-up latency and cold caches. Writing a
maximum latency to ``/dev/cpu_dma_latency`` and keeping the file open is the kernel's interface
for "do not enter idle states slower than this" (``Documentation/power/pm_qos_interface.rst``);
real-time setups such as a Franka's control PC use it instead of disabling power saving in the
BIOS. The request ends when the file is closed.
"""

from __future__ import annotations

import logging
import os
import struct

log = logging.getLogger(__name__)

#: The kernel's PM QoS device for the CPU wake-up latency.
PM_QOS_DEVICE = "/dev/cpu_dma_latency"


class CpuLatencyRequest:
    """A held request for a CPU wake-up latency of at most ``max_us`` µs (``device``: the PM
    QoS device, :data:`PM_QOS_DEVICE` by default).

    Without permission (not root, no device) it holds nothing, logs one warning and
    :attr:`held` stays ``False``; control still runs.
    """

    def __init__(self, max_us: int, device: str | None = None) -> None:
        device = device or PM_QOS_DEVICE
        if max_us < 0:
            raise ValueError(f"CPU latency must be >= 0 µs, got {max_us}")
        self.max_us = max_us
        self._fd: int | None = None
        try:
            fd = os.open(device, os.O_WRONLY)
        except OSError as e:
            log.warning("cannot hold a CPU latency of %d µs through %s: %s", max_us, device, e.strerror)
            return
        try:
            os.write(fd, struct.pack("i", max_us))
        except OSError as e:
            os.close(fd)
            log.warning("cannot hold a CPU latency of %d µs through %s: %s", max_us, device, e.strerror)
            return
        self._fd = fd

    @property
    def held(self) -> bool:
        """Whether the kernel holds the request now."""
        return self._fd is not None

    def release(self) -> None:
        """End the request (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
