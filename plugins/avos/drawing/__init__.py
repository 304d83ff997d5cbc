"""Pictures, drawn in one place low in the flow: the env's render, the evaluation, training and the report all
import them downward. Everything here takes arrays, dicts and rows and imports nothing of avos above
:mod:`avos.fileio`.

- :mod:`~avos.drawing.topdown`: top-down maps of a scan (walls, furniture, objects, the robot) and their legend;
- :mod:`~avos.drawing.sheets`: contact sheets, sample views with their ground-truth boxes;
- :mod:`~avos.drawing.plots`: the matplotlib figures (Figs. 4 and 5, learning curves), written as PNG;
- :mod:`~avos.drawing.snapshot`: a search frame (Fig. 3), the env's ``render()``;
- :mod:`~avos.drawing.frames`: an episode's frames as PNG and as an animated GIF.
"""
