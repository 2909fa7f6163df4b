"""Count the XLA compiles of one `gamma-jax` command: how many programs, of which jitted function, at what cost.

    GAMMA_JAX_COMPILE_CACHE=0 JAX_PLATFORMS=cpu python experiments/count_compiles.py [--eager-below 0.1] \
        eval manipulation --split unseen-instances --limit 4 --trials 2 --variant full \
        --out out/count_compiles/manip.json

Wraps `jax._src.compiler.backend_compile_and_load` (private: it is where every compile of jax 0.7-0.10 passes), runs
the command line given after the script's name, then prints the compiles by program name with their seconds, and
where in gamma_jax the small eager ones (under `--eager-below` seconds each: eager ops on a new shape, the programs
the persistent cache never stores) were called from. Turn the persistent cache off (as above) to count every
compile, not only the ones it misses. Prints only: nothing is written besides what the command writes.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
import traceback


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--eager-below", type=float, default=0.1,
                        help="seconds: compiles shorter than this are listed by call site")
    parser.add_argument("command", nargs=argparse.REMAINDER,
                        help="the gamma-jax command line, e.g. eval manipulation ...")
    args = parser.parse_args(argv)
    if not args.command:
        parser.error("give the gamma-jax command to count, e.g. `eval manipulation --split unseen-instances ...`")
    if not args.eager_below > 0:
        parser.error(f"--eager-below must be a positive number of seconds, got {args.eager_below}")
    eager_below, argv = args.eager_below, args.command
    import jax._src.compiler as compiler

    counts, seconds, sites = collections.Counter(), collections.Counter(), collections.Counter()
    original = compiler.backend_compile_and_load

    def counted(backend, module, *args, **kwargs):
        try:
            name = str(module.operation.attributes["sym_name"]).strip('"')
        except (AttributeError, KeyError):
            name = "?"
        start = time.perf_counter()
        result = original(backend, module, *args, **kwargs)
        elapsed = time.perf_counter() - start
        counts[name] += 1
        seconds[name] += elapsed
        if elapsed < eager_below:
            frames = [f for f in traceback.extract_stack() if "/gamma_jax/" in f.filename]
            if frames:
                sites[f"{name} {frames[-1].filename.split('gamma_jax/')[-1]}:{frames[-1].lineno}"] += 1
        return result

    compiler.backend_compile_and_load = counted
    from gamma_jax.cli import main as cli_main

    try:
        cli_main(argv)
    except SystemExit:
        pass
    print(f"\n{sum(counts.values())} compiles, {sum(seconds.values()):.1f} s")
    for name, total in seconds.most_common(25):
        print(f"  {counts[name]:4d} x {name}: {total:.2f} s")
    print(f"under {eager_below} s each, by call site in gamma_jax:")
    for site, count in sites.most_common(25):
        print(f"  {count:4d} {site}")


if __name__ == "__main__":
    main(sys.argv[1:])
