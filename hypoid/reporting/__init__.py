"""Reports and plots: offline HTML pages, Bokeh/HoloViews figures.

offline          self-contained pages with every script and stylesheet inline
plots            time histories, phase planes, spectra (HoloViews)
spectrum_figure  the Fd STD/mean spectra figure (Bokeh), shared with the dashboard
gallery          one representative point per impact type
case_report      the case report (hypoid report)
paper            the paper's figures and claims recomputed (hypoid report --paper)
paper_page       its HTML page
boundary         the exact-boundary section of the reports
map_columns      what the operating map shows, as columns (cells, contours, curves) in any units
map_figure       the operating-map figures (Bokeh), shared with the dashboard; ds.hypoid.plot() (HoloViews)
map_report       the operating-map section of the case report
"""
