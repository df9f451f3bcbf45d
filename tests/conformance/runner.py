"""Run one conformance scenario against ArduCopter SITL; started by the tests as
``unshare -n python -m tests.conformance.runner SCENARIO WORKDIR`` (a private network namespace
with loopback alone). Brings loopback up, starts ArduCopter, runs the scenario, stops
ArduCopter; prints ``RESULT <json>`` and exits 0, or prints ``FAIL <reason>`` and exits 1."""

from __future__ import annotations

import json
import subprocess
import sys
import traceback
from pathlib import Path


def main(argv: list[str]) -> int:
    from tests.conformance.scenarios import NEEDS_SECOND_PORT, NEEDS_UDP, SCENARIOS, SLOW_SCENARIOS
    from tests.conformance.vehicles import started

    name, workdir = argv[0], Path(argv[1])
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    try:
        with started("arducopter", udp=name in NEEDS_UDP,
                     second_port=name in NEEDS_SECOND_PORT) as vehicle:
            result = {**SCENARIOS, **SLOW_SCENARIOS}[name](vehicle, workdir)
    except AssertionError as exc:
        print(f"FAIL {exc}", flush=True)
        return 1
    except Exception as exc:  # noqa: BLE001 - reported to the test, with the traceback
        traceback.print_exc()
        print(f"FAIL {type(exc).__name__}: {exc}", flush=True)
        return 1
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
