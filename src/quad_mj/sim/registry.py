"""The native callback's registry: its layout and the process's one table (:mod:`quad_mj.sim.native`).

One int64 table, exported to the compiled callback as the linker symbol :data:`SYMBOL`: a header
(:data:`HEADER` words: a magic number, the highest slot in use, the misses, the mjData/mjModel field
offsets in words) and :data:`CAPACITY` slots of :data:`SLOT` words, one per registered ``MjData``
(its address as the key, its model's, a busy flag, calls, a code, the owner tag, sizes nq, nv,
nbody, nu, and the addresses and shapes of lanes, W, X, clock).
"""

from __future__ import annotations

import numpy as np

# slot codes (Registration.code)
OK, STEP_RAISED, WRONG_MODEL, WRONG_CALLBACK = 0, 1, 2, 3
CODE_NAMES = {OK: "ok", STEP_RAISED: "the step function raised an exception",
              WRONG_MODEL: "the MjData was stepped with another MjModel than it was registered with",
              WRONG_CALLBACK: "the MjData is registered with another native callback"}

SYMBOL = "quad_mj_native_registry_v1"
CAPACITY = 256  # MjData registered at once
HEADER, SLOT = 32, 32  # int64 words
# header words
H_MAGIC, H_HIGH, H_MISSES, H_LASTMISS, H_DWORDS, H_MWORDS, H_DT = 0, 1, 2, 3, 4, 5, 6
H_QPOS, H_QVEL, H_XMAT, H_XFRC, H_CTRL, H_AFRC = 8, 9, 10, 11, 12, 13
# slot words
(K_KEY, K_MODEL, K_BUSY, K_CALLS, K_CODE, K_OWNER, K_NQ, K_NV, K_NBODY, K_NU, K_LANES, K_G, K_NL, K_W, K_NW,
 K_X, K_NX, K_CLOCK, K_NCLOCK) = range(19)
MAGIC = 0x716D6A6E  # 'qmjn'

_TABLE = np.zeros(HEADER + CAPACITY * SLOT, dtype=np.int64)

__all__ = ["OK", "STEP_RAISED", "WRONG_MODEL", "WRONG_CALLBACK", "CODE_NAMES", "SYMBOL", "CAPACITY", "HEADER", "SLOT",
           "H_MAGIC", "H_HIGH", "H_MISSES", "H_LASTMISS", "H_DWORDS", "H_MWORDS", "H_DT", "H_QPOS", "H_QVEL", "H_XMAT",
           "H_XFRC", "H_CTRL", "H_AFRC", "K_KEY", "K_MODEL", "K_BUSY", "K_CALLS", "K_CODE", "K_OWNER", "K_NQ", "K_NV",
           "K_NBODY", "K_NU", "K_LANES", "K_G", "K_NL", "K_W", "K_NW", "K_X", "K_NX", "K_CLOCK", "K_NCLOCK", "MAGIC"]
