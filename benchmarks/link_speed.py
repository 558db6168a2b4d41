"""What the bench link adds to a step: read, write and read-back over Modbus TCP and
OPC UA on 127.0.0.1, against the same three calls on the FMU in this process.

Starts the virtual lab's servers in this process (a bank of the paper map's
signals, cosim.bench), connects the controller's clients (pymodbus, asyncua) and
times, ``--repeat`` times each: the step's measurements read (everything the
controller reads), its setpoints, gains and on/off bit written, and those read
back. The baseline, in the same process: the paper's FMU, ``get_vector`` of the
same outputs, ``set`` of the same inputs, ``get_vector`` of the inputs. Prints
the medians (ms) and each protocol's ratio to the baseline.

    python benchmarks/link_speed.py [--repeat 300]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from cosim.bench.bank import Bank
from cosim.bench.lab import serving
from cosim.bench.modbus_server import ModbusServer
from cosim.bench.opcua_server import OpcUaServer
from cosim.config import ExperimentConfig
from plant import FMUFactory
from plant.bench import Bench
from plant.build import build_fmu
from plant.signalmap import needs

ROOT = Path(__file__).resolve().parents[1]
SETPOINTS = {"u_F": 0.6, "u_B": -0.1, "u_PV": 1.2, "delta_F": 1.0, "chi_F": 0.314,
             "chi_B": 3.141}


def timed(fn, repeat: int) -> float:
    """The median wall time of ``fn()``, ms."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return 1e3 * statistics.median(out)


def over(link, reads, inputs, repeat: int) -> tuple[float, float, float]:
    """(read, write, read-back) medians over ``link``, ms."""
    link.read(reads)   # connect (and, on OPC UA, open the session) outside the timing
    try:
        return (timed(lambda: link.read(reads), repeat),
                timed(lambda: link.write(SETPOINTS), repeat),
                timed(lambda: link.read(inputs), repeat))
    finally:
        link.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=300)
    args = ap.parse_args()
    cfg = ExperimentConfig()
    want = needs(cfg.topology)
    reads = tuple(n for n, w in want.items() if w.access == "read")
    rows = {}

    plant = FMUFactory(build_fmu()).open(cfg.plant_parameters(),
                                         {**SETPOINTS, "w_PV": 0.5, "w_L": 1.0})
    fmu_reads = tuple(n for n in reads if n not in ("t",))
    inputs = tuple(SETPOINTS)
    reals = tuple(n for n in inputs if not n.startswith("delta_"))
    bits = tuple(n for n in inputs if n.startswith("delta_"))

    def read_back():
        plant.get_vector(reals)
        plant.get_flags(bits)

    rows["FMU, in process"] = (timed(lambda: plant.get_vector(fmu_reads), args.repeat),
                               timed(lambda: plant.set(**SETPOINTS), args.repeat),
                               timed(read_back, args.repeat))
    plant.close()

    for protocol, port in (("modbus", 15020), ("opcua", 14840)):
        bench = Bench.load(ROOT / "examples" / "bench" / "paper.toml", cfg.topology,
                           protocol=protocol, port=port)
        bank = Bank({n: 0.5 for n in bench.map.registers})
        server = (ModbusServer(bank, bench.map, "127.0.0.1", port) if protocol == "modbus"
                  else OpcUaServer(bank, bench.map, "127.0.0.1", port, [*SETPOINTS, "step"]))
        with serving(server):
            rows[f"{protocol}, 127.0.0.1"] = over(bench.open(), reads, inputs, args.repeat)

    base = sum(rows["FMU, in process"])
    print(f"medians of {args.repeat} calls, ms: measurements ({len(reads)} signals), "
          f"writes ({len(SETPOINTS)}), read-back ({len(SETPOINTS)})\n")
    print("| path | read | write | read-back | a step's link | x the FMU's |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, (r, w, b) in rows.items():
        print(f"| {name} | {r:.3f} | {w:.3f} | {b:.3f} | {r + w + b:.3f} | "
              f"{(r + w + b) / base:.0f} |")


if __name__ == "__main__":
    main()
