"""The `capture` command: training views of every catalogue object, written to a folder."""
from __future__ import annotations

import time

from ..learning import capture
from ._common import backend

def cmd_capture(args) -> dict:
    t0 = time.perf_counter()
    manifest = capture(args.out, args.samples_per_object, args.seed, args.catalogue,
                       progress=not args.json, mode=args.mode, overwrite=args.overwrite, backend=backend(args))
    seconds = time.perf_counter() - t0
    result = {"out": str(args.out), "views": manifest["views"], "missed": manifest["missed"],
              "objects": manifest["objects"], "seed": args.seed, "seconds": round(seconds, 2),
              "data_hash": manifest["data_hash"]}
    if not args.json:
        print(f"{manifest['views']} views of {len(manifest['objects'])} objects in {args.out} "
              f"({manifest['missed']} views found nothing) in {seconds:.1f} s; data hash {manifest['data_hash']}")
    return result
