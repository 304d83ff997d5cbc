"""Pictures and reports: top-down maps, contact sheets, and ``avos report``.

- :mod:`~avos.report.build`: :func:`~avos.report.build.build_report`, the Markdown and HTML report;
- :mod:`~avos.report.inputs`: the evaluation output folders it reads (found by their summary.json);
- :mod:`~avos.report.tables`: Tables I–IV (and the numbers of Fig. 5);
- :mod:`~avos.report.episodes`: the Fig. 3 snapshot and one animated episode per method;
- :mod:`~avos.report.topdown`, :mod:`~avos.report.sheets`: top-down maps and contact sheets of a world.

Figs. 4 and 5 are drawn by the evaluation's own plot functions (:mod:`avos.evaluation.subtasks`).
"""
