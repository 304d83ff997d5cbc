"""``avos report``: the Markdown and HTML report of evaluations.

- :mod:`~avos.report.build`: :func:`~avos.report.build.build_report`, the Markdown and HTML report;
- :mod:`~avos.report.inputs`: the evaluation output folders it reads (found by their summary.json);
- :mod:`~avos.report.tables`: Tables I–IV (and the numbers of Fig. 5);
- :mod:`~avos.report.verdict`: the opening verdict, the agent against the best baseline in each table cell;
- :mod:`~avos.report.intervals`: the intervals it computes (paired differences, means over seeds, the probability
  of improvement), from the per-task successes of :mod:`~avos.report.tasks`;
- :mod:`~avos.report.episodes`: one episode per method, a poster (its last frame; Fig. 3) and a GIF;
- :mod:`~avos.report.scaling`: ``avos scaling``, success against the number of training scans, from the
  evaluations of several training-set sizes.

Methods are shown by their display names (:mod:`avos.evaluation.names`) everywhere.

Figs. 4 and 5, the top-down map's legend and the world's pictures are drawn by :mod:`avos.drawing`, as the
evaluation and ``avos world-stats`` draw them.
"""
