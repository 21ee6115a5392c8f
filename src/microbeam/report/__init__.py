"""Self-contained HTML reports a reviewer can open offline.

* :mod:`~microbeam.report.reproduction` - ``report.html`` of a reproduction (section 5).
"""
