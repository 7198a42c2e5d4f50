"""The compiled sampling kernels' cache and its compile helpers: ``python -m quadsbs.kernels status | cancel |
clear | compile [OVERRIDES ...]``.

- ``status``: the helpers compiling or queued (one compiles at a time per cache; each since when, for which
  kernels) and the cached packages (complete or not, size, compile times).
- ``cancel``: stop every helper (what they finished stays cached; a later run compiles the rest).
- ``clear``: cancel, then delete the cache.
- ``compile controller=naive robot=go2 ...``: fill the cache for a configuration now, in this terminal,
  with progress (Hydra overrides, as ``quadsbs.run`` takes them), so that the first run of it starts
  compiled.

The cache is ``$QUADSBS_KERNEL_CACHE``, else ``~/.cache/quadsbs/kernels`` (``quadsbs.mpc.sampling.compiled``).
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
import time

from quadsbs.mpc.sampling.compiled import cache_root, cached, cancel_helpers, helpers

log = logging.getLogger("quadsbs")


def status() -> str:
    """The helpers and the cache as a few lines of text."""
    now, lines = time.time(), [f"kernel cache: {cache_root()}"]
    running = helpers()
    lines.append(f"helpers: {len(running) or 'none'}")
    for fields in running:
        what = f"compiling {fields['package']}" if fields["state"] == "compiling" else "queued"
        lines.append(f"  pid {fields['pid']}: {what} for {now - fields['since']:.0f} s "
                     f"(started {now - fields['started']:.0f} s ago): {fields['kernels']}")
    entries = cached()
    lines.append(f"cached: {len(entries) or 'nothing'}")
    for entry in entries:
        seconds = sum(t["export_s"] + t["compile_s"] for t in entry["timings"].values())
        state = f"complete, compiled in {seconds:.0f} s" if entry["complete"] else "partial"
        lines.append(f"  {entry['key']}: {', '.join(entry['packages']) or 'no packages'} ({state}, "
                     f"{entry['bytes'] / 1e6:.1f} MB)")
    return "\n".join(lines)


def compile_kernels(overrides: list[str]) -> str:
    """Compile (or find cached) the kernels of the configuration ``overrides`` name, waiting, with progress."""
    from quadsbs.config import load_config
    from quadsbs.control.locomotion import LocomotionController
    from quadsbs.mpc.sampling.config import SamplingConfig
    from quadsbs.robots.description import load_robot

    cfg = load_config(overrides)
    if not isinstance(cfg.controller, SamplingConfig) or not cfg.controller.solve.compile:
        return (f"{cfg.controller.name}: no compiled kernels (a sampling controller with "
                "controller.solve.compile=true has them)")
    start = time.perf_counter()
    controller = LocomotionController.from_config(cfg, load_robot(cfg.robot))
    controller.warm_up(wait=True)
    controller.close()
    return f"{' '.join(overrides) or 'the default config'}: kernels ready after {time.perf_counter() - start:.0f} s"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["status", "cancel", "clear", "compile"])
    parser.add_argument("overrides", nargs="*", help="compile: Hydra overrides (controller=naive robot=go2 ...)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    if args.overrides and args.action != "compile":
        parser.error(f"{args.action} takes no overrides")
    if args.action == "status":
        print(status())
    elif args.action in ("cancel", "clear"):
        stopped = cancel_helpers()
        print(f"stopped {len(stopped)} helper(s){': pids ' + ', '.join(map(str, stopped)) if stopped else ''}")
        if args.action == "clear":
            time.sleep(0.5 if stopped else 0.0)  # let them let go of their files
            root = cache_root()
            shutil.rmtree(root, ignore_errors=True)
            print(f"deleted {root}")
    else:
        from hydra.errors import HydraException

        from quadsbs.validation import ConfigError

        try:
            print(compile_kernels(args.overrides))
        except (ConfigError, HydraException) as error:  # Hydra's lists a group's options
            print(f"invalid configuration: {str(error).split('Config search path')[0].strip()}", file=sys.stderr)
            raise SystemExit(2) from None


if __name__ == "__main__":
    main()
