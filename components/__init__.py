"""The hypoid dashboard: Panel components, installed as ``hypoid.components``.

``Dashboard`` (:mod:`.dashboard`) composes them; ``hypoid serve`` (:mod:`.serve`) serves it.  The engine
never imports this package; importing the package itself loads no Panel (``serve`` registers its
subcommand without it), ``Dashboard`` loads on first use.

parameters  SweepParameters (inputs, URL-synced), PointSelection (inspected point)
compute     SweepRunner: cached sweeps in Panel's thread pool
latest      LatestWins: the latest-request-wins rule of every background computation
controls    Controls, HarmonicControls, TableControls: sidebar widgets (throttled), mesh-table upload
units_controls  DisplaySettings (units switch, gear pair; URL-synced), UnitsControls: sidebar card
spectra     SpectrumView: Fd STD and mean against frequency (Bokeh, spectrum_figure)
branches    BranchRunner: periodic-orbit branches for the spectra overlay, on request
inspector   InspectorView: time histories, phase plane and spectrum of one point
gallery     GalleryView: one example per impact type (the paper's Figs 8 and 9)
verdict     VerdictView: max STD / Fs, "jumps expected" or "linear"
downloads   DownloadsView: CSV and netCDF, generated in memory
lifecycle   session teardown, memory release, local resources
serve       the ``hypoid serve`` subcommand
notebook    extension(): HoloViews/Panel notebook output with every resource embedded (offline)
"""

__all__ = ["Dashboard"]


def __getattr__(name):
    if name == "Dashboard":
        from hypoid.components.dashboard import Dashboard

        return Dashboard
    raise AttributeError(f"module 'hypoid.components' has no attribute {name!r}")
