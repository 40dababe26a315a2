"""Named workspaces: each flat array a compiled kernel works on, declared once.

A :class:`Workspace` is an ordered list of :class:`Field` (name, shape, unit, meaning). From
that one declaration come

* the offsets the kernels index with (module-level ints, which numba compiles as
  constants: ``ST = PLANT.offset("state")``), so no kernel holds a literal offset;
* the named NumPy views Python and the tests read and write (:meth:`Workspace.views`);
* for the log, the column layout, the CSV header and the documentation table
  (:meth:`Workspace.table`).

A field's size may name a parameter of the workspace (``"nu"`` actuators, ``"n"`` RBF
centres): such a workspace is laid out for given sizes with :meth:`Workspace.layout`, and
only the fields before the first sized one have offsets that do not depend on them
(:meth:`Workspace.offset` refuses the others, so a kernel cannot bake in a wrong one).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from types import SimpleNamespace

import numpy as np

__all__ = ["Field", "Workspace", "Layout"]


@dataclasses.dataclass(frozen=True)
class Field:
    """One named block of a workspace.

    shape: a tuple of ints and size names (e.g. ``(3,)``, ``("nu",)``, ``(6, "n")``); unit and
    doc: for the documentation; parts: names of the components (a vector's CSV column
    suffixes, e.g. ``("x", "y", "z")``; ``()`` for one column per actuator).
    """

    name: str
    shape: tuple[int | str, ...] = (1,)
    unit: str = "-"
    doc: str = ""
    parts: tuple[str, ...] | None = None

    def size(self, sizes: dict[str, int]) -> int:
        return math.prod(int(sizes[d]) if isinstance(d, str) else d for d in self.shape)

    def dims(self, sizes: dict[str, int]) -> tuple[int, ...]:
        return tuple(int(sizes[d]) if isinstance(d, str) else d for d in self.shape)

    @property
    def fixed(self) -> bool:
        return all(isinstance(d, int) for d in self.shape)


class Layout:
    """A workspace laid out for given sizes: offsets, total size, views."""

    def __init__(self, ws: Workspace, sizes: dict[str, int]) -> None:
        self.workspace, self.sizes = ws, dict(sizes)
        self.offsets: dict[str, int] = {}
        self._blocks: list[tuple[str, int, int, tuple[int, ...] | None]] = []  # name, offset, size, shape (>1-D)
        o = 0
        for f in ws.fields:
            self.offsets[f.name] = o
            dims = f.dims(self.sizes)
            n = math.prod(dims)
            self._blocks.append((f.name, o, n, dims if len(dims) > 1 else None))
            o += n
        self.size = o

    def slice(self, name: str) -> slice:
        o = self.offsets[name]
        return slice(o, o + self.workspace.field(name).size(self.sizes))

    def views(self, arr: np.ndarray, base: int = 0) -> SimpleNamespace:
        """Views of ``arr[base:base+size]`` by field name (scalars as (1,) views, shaped fields reshaped)."""
        out = {}
        for name, o, n, dims in self._blocks:
            v = arr[base + o : base + o + n]
            out[name] = v if dims is None else v.reshape(dims)
        return SimpleNamespace(**out)


class Workspace:
    """An ordered declaration of fields (see the module docstring)."""

    def __init__(self, name: str, fields: list[Field], dtype: type = np.float64) -> None:
        self.name, self.fields, self.dtype = name, tuple(fields), dtype
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"workspace {name}: duplicate field names")
        self._by_name = {f.name: f for f in self.fields}
        self._fixed: dict[str, int] = {}
        o = 0
        for f in self.fields:
            self._fixed[f.name] = o
            if not f.fixed:
                break
            o += f.size({})
        self._fixed_size = o if all(f.fixed for f in self.fields) else None
        self._layouts: dict[tuple[tuple[str, int], ...], Layout] = {}

    def field(self, name: str) -> Field:
        return self._by_name[name]

    def offset(self, name: str) -> int:
        """The offset of ``name``, which must not depend on a size parameter."""
        if name not in self._fixed:
            raise KeyError(f"workspace {self.name}: the offset of '{name}' depends on a size; use layout()")
        return self._fixed[name]

    def offsets(self, *names: str) -> tuple[int, ...]:
        return tuple(self.offset(n) for n in names)

    def index(self) -> tuple[int, ...]:
        """The offsets by field name as a named tuple (``PL.mass``, ``LN.qpos_adr``): the named view
        a compiled kernel indexes its workspace with (dm_control's ``index`` is the model). numba
        folds a global named tuple into constants, so the machine code is that of integer
        constants. Holds every field whose offset does not depend on a size parameter."""
        names = [f.name for f in self.fields if f.name in self._fixed]
        cls = collections.namedtuple(f"{self.name.title().replace('_', '')}Index", names, module=__name__)
        return cls(*(self._fixed[n] for n in names))

    @property
    def size(self) -> int:
        """Total size of a workspace without size parameters."""
        if self._fixed_size is None:
            raise KeyError(f"workspace {self.name} has sized fields; use layout()")
        return self._fixed_size

    def layout(self, **sizes: int) -> Layout:
        """This workspace laid out for ``sizes`` (made once per sizes: a runner lays out the same
        workspaces for every lane)."""
        key = tuple(sorted(sizes.items()))
        out = self._layouts.get(key)
        if out is None:
            out = self._layouts[key] = Layout(self, sizes)
        return out

    def views(self, arr: np.ndarray, base: int = 0, **sizes: int) -> SimpleNamespace:
        return self.layout(**sizes).views(arr, base)

    def table(self) -> str:
        """A Markdown table of the fields: name, shape, unit, meaning."""
        rows = ["| field | shape | unit | meaning |", "| --- | --- | --- | --- |"]
        for f in self.fields:
            shape = "(N, " + ", ".join(str(d) for d in f.shape) + ")" if f.shape != (1,) else "(N,)"
            rows.append(f"| `{f.name}` | {shape} | {f.unit} | {f.doc} |")
        return "\n".join(rows)
