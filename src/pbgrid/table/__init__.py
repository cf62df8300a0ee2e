"""Force tables: build specs, the netCDF table file, and the parallel, resumable builder.

The file format is described in docs/tables.md. Importing this package is cheap: the
executor (and dask) are imported only when a build runs.
"""

from .errors import JournalError, SpecError, TableFileError, TableInputError
from .schema import open_table, write_table

__all__ = ["open_table", "write_table", "TableInputError", "SpecError", "TableFileError",
           "JournalError"]
