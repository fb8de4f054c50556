"""Export of designed controllers as embeddable code (docs/export.md).

:func:`~l1coord.export.c.to_c` writes a controller of the library as C99 (a header, a source file
and an ``example_main.c``): a state struct, an ``init`` and a ``step`` called at
the simulation's step ``h``, with the adaptive law running every ``T_s`` inside
``step``, translated from the very kernels the compiled engine runs.
"""

from .c import PRECISIONS, SUPPORTED, CExport, to_c

__all__ = ["to_c", "CExport", "PRECISIONS", "SUPPORTED"]
