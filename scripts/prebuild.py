"""Compile the closed loops a first run most often needs for a generic CPU, into src/quad_mj/prebuilt/.

    python scripts/prebuild.py          # rebuild (4 steps, 3-5 min on 2 cores), replacing what is there
    python scripts/prebuild.py --check  # exit 1 when the prebuilt files are not those of these sources

A step's machine code depends on quad-mj's sources and numba's version, which name the cache folder
(:func:`quad_mj.jit.cache_dir`); the prebuilt files are valid for that folder only, and
``tests/integration/test_prebuilt.py`` fails when they are stale: run this after changing a source
file the cache key covers (docs/speed.md, "Prebuilt closed loops"). What it builds: each built-in
controller kernel alone and all of them together (the lanes of a mixed batch), no plant effects
(:func:`quad_mj.warmup.all_steps`), compiled in a fresh cache folder with ``NUMBA_CPU_NAME=generic``
(code that runs on any CPU of this platform; the same numbers as the host's, see
:func:`quad_mj.sim.objcode.host_matches`). Only each step's native callback (one object file and
its JSON) and its index entry are kept: that is all a run of it loads.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "quad_mj" / "prebuilt"
KEEP = (".o", ".json", ".compiled")

_BUILD = """
from quad_mj.warmup import all_steps, warm
steps = [s for s in all_steps() if s.label.endswith("no effects")]
warm(steps)
"""


def cache_folder_name() -> str:
    """The cache folder name of these sources and this numba (what the prebuilt files belong to)."""
    code = "import quad_mj.jit as j, pathlib; print(pathlib.Path(j.cache_dir()).name)"
    env = {**os.environ, "QUAD_MJ_PREBUILT": "0"}
    return subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                          env=env).stdout.strip()


def sources_hash() -> str:
    """The hash of the sources the cache key covers, without numba's version (:func:`quad_mj.jit.cache_dir`
    hashes both): what makes the prebuilt files stale, whatever numba is installed."""
    import hashlib

    from quad_mj import jit

    return str(jit.hash_sources(hashlib.sha256()).hexdigest()[:16])


def manifest() -> dict | None:
    try:
        return json.loads((OUT / "MANIFEST.json").read_text())
    except (OSError, ValueError):
        return None


def check() -> int:
    man, src = manifest(), sources_hash()
    if man is None or man.get("sources") != src:
        have = man.get("sources") if man else "none"
        print(f"prebuilt: stale (built from sources {have}, these are {src}): run python scripts/prebuild.py")
        return 1
    missing = [f for f in man.get("files", []) if not (OUT / f).is_file()]
    if missing:
        print(f"prebuilt: {len(missing)} file(s) of MANIFEST.json missing, e.g. {missing[0]}")
        return 1
    print(f"prebuilt: current (sources {src}, {man['cache_folder']}, {len(man['files'])} files)")
    return 0


def build() -> int:
    name = cache_folder_name()
    with tempfile.TemporaryDirectory(prefix="quad-mj-prebuild-") as tmp:
        env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
        env.update(QUAD_MJ_CACHE_DIR=tmp, QUAD_MJ_PREBUILT="0", NUMBA_CPU_NAME="generic", MUJOCO_GL="disable")
        subprocess.run([sys.executable, "-c", _BUILD], check=True, env=env)
        steps = Path(tmp, name, "steps")
        files = sorted(f.name for f in steps.iterdir() if f.suffix in KEEP and not f.name.startswith("."))
        for f in files:
            if f.endswith(".json"):
                cpu = json.loads((steps / f).read_text())["host"]["cpu"]
                assert cpu == "generic", f"{f}: compiled for {cpu}, not the generic CPU"
        shutil.rmtree(OUT, ignore_errors=True)
        OUT.mkdir(parents=True)
        for f in files:
            shutil.copyfile(steps / f, OUT / f)
    import numba

    man = {"cache_folder": name, "sources": sources_hash(), "numba": numba.__version__,
           "python": "{}.{}".format(*sys.version_info[:2]),
           "platform": sys.platform, "machine": platform.machine(),
           "built_by": "python scripts/prebuild.py", "files": files}
    (OUT / "MANIFEST.json").write_text(json.dumps(man, indent=1) + "\n")
    size = sum((OUT / f).stat().st_size for f in files)
    print(f"prebuilt: {len(files)} files, {size / 1024:.0f} KiB, for {name} in {OUT.relative_to(ROOT)}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when the prebuilt files are stale")
    a = ap.parse_args()
    return check() if a.check else build()


if __name__ == "__main__":
    sys.exit(main())
