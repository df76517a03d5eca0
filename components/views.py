"""The base of the dashboard's views of one sweep: the runner they show and the units they show it in."""
from __future__ import annotations

import param
from panel.viewable import Viewer

from .compute import SweepRunner
from .units_controls import DisplaySettings


class SweepView(Viewer):
    """A view of ``runner``'s current sweep in the units of ``display`` (a private dimensionless
    :class:`DisplaySettings` when none is shared, so that a view also works on its own)."""

    runner = param.ClassSelector(class_=SweepRunner)
    display = param.ClassSelector(class_=DisplaySettings, doc="Units of the plots and numbers")

    def __init__(self, **kw):
        super().__init__(**kw)
        if self.display is None:
            self.display = DisplaySettings()
