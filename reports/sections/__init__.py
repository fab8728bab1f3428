"""The report's sections, one module each (composed by :mod:`reports.content`)."""
