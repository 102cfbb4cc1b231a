"""Export of a controller's step to C: a self-contained source and header (libm only).

:func:`export_c` writes ``<name>.c`` and ``<name>.h`` for any controller with a
symbolic step (the NIMC with an exact or fuzzy inverse, the adaptive fuzzy NIMC with its
RLS update in place, :mod:`~nimc_toolbox.simulation._rls_kernel`, PID, PID-FLC). The C
text is :func:`c_files`' (:mod:`~nimc_toolbox.simulation._c_source`, which the compiled
adaptive loop of ``simulate`` shares).
"""

from ..simulation import CFiles, c_files, check_c_name
from ._export import ExportedC, check_export_folder, export_c

__all__ = ["CFiles", "ExportedC", "c_files", "check_c_name", "check_export_folder", "export_c"]
