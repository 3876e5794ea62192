"""Print a JSON record with its timing, path and thread fields removed (behaviour_hashes.sh)."""
import json
import sys

DROP = {"seconds", "wall_seconds", "threads", "out", "outputs", "table", "cache", "path",
        "started", "finished", "elapsed_seconds", "cempack_version", "host", "max-memory"}


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in DROP and not k.endswith("_seconds")}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


print(json.dumps(strip(json.load(open(sys.argv[1]))), sort_keys=True))
