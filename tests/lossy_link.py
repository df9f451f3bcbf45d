"""A lossy MAVLink link for tests: a UDP relay on loopback that drops a share of the datagrams in
each direction and duplicates some (seeded, so a run can be repeated)."""

import random
import socket
import threading
import time


class LossyProxy:
    """Ground station -> ``port`` (front) -> relay -> vehicle, and back.

    The vehicle side is ``vehicle_port`` on loopback, or, where None, whoever sends to
    ``back_port`` first (a vehicle that is itself a UDP client, such as ArduPilot's
    ``udpclient:`` serial or our SITL's ``udpout:``)."""

    def __init__(self, vehicle_port=None, drop=0.2, duplicate=0.1, seed=0, lifetime=300.0):
        self.rng = random.Random(seed)
        self.drop, self.duplicate = drop, duplicate
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.vehicle = ("127.0.0.1", vehicle_port) if vehicle_port else None
        self.client = None
        self.port = self.front.getsockname()[1]
        self.back_port = self.back.getsockname()[1]
        self.counts = {"passed": 0, "dropped": 0}
        self.lifetime = lifetime
        self.stop = threading.Event()
        self._lock = threading.Lock()
        for sock in (self.front, self.back):
            sock.settimeout(0.05)
        self.threads = [threading.Thread(target=self._pump, args=(self.front, True), daemon=True),
                        threading.Thread(target=self._pump, args=(self.back, False), daemon=True)]
        for t in self.threads:
            t.start()

    def _pump(self, sock, from_client):
        deadline = time.monotonic() + self.lifetime  # bounded: stops by itself
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                data, addr = sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            if from_client:
                self.client = addr
            elif self.vehicle is None:
                self.vehicle = addr
            target = self.vehicle if from_client else self.client
            out = self.back if from_client else self.front
            with self._lock:
                lost = self.rng.random() < self.drop
                copies = 2 if self.rng.random() < self.duplicate else 1
            if target is None or lost:
                self.counts["dropped"] += 1
                continue
            self.counts["passed"] += 1
            for _ in range(copies):
                try:
                    out.sendto(data, target)
                except OSError:
                    pass

    def close(self):
        self.stop.set()
        for t in self.threads:
            t.join(timeout=2)
        self.front.close()
        self.back.close()
