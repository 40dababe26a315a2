"""The firmware's C functions called from compiled code: struct layouts and calls through addresses.

The compiled firmware controllers (``quad_mj.controllers.crazyflie``) keep the firmware's structs
(``state_t``, ``sensorData_t``, ``setpoint_t``, ``control_t``, the motor lists, Mellinger's and Lee's
``self``) as raw bytes inside their float64 workspace and call the C functions of their own copy
of the library (:func:`quad_mj.firmware.bindings.fresh`) by address, from the compiled step:

* :func:`struct_layout` compiles and runs a small C program against the firmware tree's headers
  (the flags of its ``bindings/setup.py``) that prints ``sizeof`` and ``offsetof`` of every field
  used, once per build (cached next to it as ``quad-mj-layout.json``);
* :func:`addresses` finds the C functions in a library copy; ``quad_mj.controllers.ccall`` calls
  them by address from the kernel (kept in the controllers package, whose sources key numba's
  cache: the kernel inlines those calls).

Addresses of x86-64 and arm64 user space are below 2^48, so they are exact as float64 workspace
entries.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sysconfig
from pathlib import Path

from quad_mj.firmware.build import FirmwareError

__all__ = ["struct_layout", "addresses", "FIELDS"]

FIELDS = {
    "state_t": ["attitude.roll", "attitude.pitch", "attitude.yaw", "attitudeQuaternion.x", "attitudeQuaternion.y",
                "attitudeQuaternion.z", "attitudeQuaternion.w", "position.x", "position.y", "position.z",
                "velocity.x", "velocity.y", "velocity.z"],
    "sensorData_t": ["gyro.x", "gyro.y", "gyro.z", "acc.z"],
    "setpoint_t": ["attitude.yaw", "attitudeRate.yaw", "position.x", "position.y", "position.z", "velocity.x",
                   "velocity.y", "velocity.z", "acceleration.x", "acceleration.y", "acceleration.z", "mode.x",
                   "mode.y", "mode.z", "mode.roll", "mode.pitch", "mode.yaw", "mode.quat"],
    "control_t": [],
    "motors_thrust_uncapped_t": ["list"],
    "motors_thrust_pwm_t": ["list"],
    "controllerMellinger_t": ["mass"],
    "controllerLee_t": ["mass"],
}
"""The structs the compiled path lays out, and the fields it writes or reads (byte offsets)."""
_INCLUDE = ["src/modules/interface", "src/modules/interface/controller", "src/modules/interface/kalman_core",
            "src/modules/interface/outlierfilter", "src/hal/interface", "src/utils/interface/lighthouse",
            "src/utils/interface", "build/include/generated", "src/config", "src/drivers/interface",
            "src/platform/interface", "vendor/CMSIS/CMSIS/DSP/Include", "vendor/CMSIS/CMSIS/Core/Include"]
_HEADERS = ["stabilizer_types.h", "controller_mellinger.h", "controller_lee.h", "power_distribution.h"]


def struct_layout(build: Path) -> dict[str, dict[str, int]]:
    """{struct: {"size": bytes, field: byte offset}} for :data:`FIELDS`, from the tree the bindings in
    ``build`` (the tree copy's ``build/``) were made from; also {"modes": {"modeAbs": n, "modeDisable": n}}.

    Raises:
      FirmwareError: the probe does not compile or run (the message names the compiler's last line).
    """
    cache = build.parent.parent / "quad-mj-layout.json"
    if cache.is_file():
        return json.loads(cache.read_text())
    tree = build.parent
    lines = ["#include <stdio.h>", "#include <stddef.h>", *[f'#include "{h}"' for h in _HEADERS],
             "int main(void) {", '  printf("{");']
    items = []
    for s, fields in FIELDS.items():
        items.append(f'printf("\\"{s}\\": {{\\"size\\": %zu", sizeof({s}));')
        items += [f'printf(", \\"{f}\\": %zu", offsetof({s}, {f}));' for f in fields]
        items.append('printf("}, ");')
    items.append('printf("\\"modes\\": {\\"modeAbs\\": %d, \\"modeDisable\\": %d}", (int)modeAbs, '
                 '(int)modeDisable);')
    lines += [f"  {x}" for x in items] + ['  printf("}\\n");', "  return 0;", "}"]
    src, exe = build.parent.parent / "quad-mj-layout.c", build.parent.parent / "quad-mj-layout"
    src.write_text("\n".join(lines) + "\n")
    cc = (sysconfig.get_config_var("CC") or "cc").split()
    cmd = [*cc, "-DUNIT_TEST_MODE", *[f"-I{tree / i}" for i in _INCLUDE], str(src), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        last = [ln for ln in r.stderr.splitlines() if ln.strip()][-1:] or [""]
        raise FirmwareError(f"firmware: the struct-layout probe does not compile: {last[0][:300]}")
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    layout = json.loads(out)
    tmp = cache.with_suffix(".tmp")
    tmp.write_text(json.dumps(layout, indent=1))
    tmp.replace(cache)
    return layout


def addresses(so: str) -> dict[str, int]:
    """Addresses of the C functions the compiled path calls, in the library loaded from ``so``
    (the copy a controller owns: ``ctypes`` opens the image the extension loader already mapped)."""
    lib = ctypes.CDLL(so)
    names = ("controllerPid", "controllerBrescianini", "controllerMellinger", "controllerLee", "powerDistribution",
             "powerDistributionCap", "controllerPidInit", "controllerBrescianiniInit", "controllerMellingerInit",
             "controllerLeeInit")
    out = {}
    for n in names:
        try:
            out[n] = int(ctypes.cast(getattr(lib, n), ctypes.c_void_p).value or 0)
        except AttributeError:
            raise FirmwareError(f"firmware: {so} does not export {n} (rebuild with 'quad-mj firmware build')") from None
    return out
