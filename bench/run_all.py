"""Every benchmark in one run, one table of ratios against the bare libraries (docs/benchmarks.md).

    bench/run [--quick]

Each ratio compares two things measured in this same run on this machine: ours and the bare
library doing the same work (times: bare / ours, so 1 is as fast as the bare calls).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_controller_update  # noqa: E402
import bench_embedded_loop  # noqa: E402
import bench_impedance  # noqa: E402
import bench_instructions  # noqa: E402
import bench_multivariable  # noqa: E402
import bench_planning  # noqa: E402
import bench_recording  # noqa: E402
import bench_ros_lockstep  # noqa: E402
import bench_services  # noqa: E402
import bench_studies  # noqa: E402
from table import Row, machine, markdown  # noqa: E402

BENCHES = (bench_embedded_loop, bench_instructions, bench_controller_update, bench_multivariable,
           bench_impedance, bench_planning, bench_recording, bench_ros_lockstep,
           bench_services, bench_studies)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='short runs (a minute or two)')
    args = parser.parse_args()
    rows = []
    for bench in BENCHES:
        print(f'running {bench.__name__} ...', file=sys.stderr, flush=True)
        try:
            rows += bench.rows(args.quick)
        except Exception as error:  # one broken bench must not lose the others' rows
            rows.append(Row(bench.__name__, f'failed: {type(error).__name__}: {error}', '',
                            '', None))
    print(f'Measured on {machine()}{" (--quick)" if args.quick else ""}, one run:\n')
    print(markdown(rows))


if __name__ == '__main__':
    main()
