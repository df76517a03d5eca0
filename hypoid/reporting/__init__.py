"""Reports and plots: offline HTML pages, Bokeh/HoloViews figures.

offline          self-contained pages with every script and stylesheet inline
plots            time histories, phase planes, spectra (HoloViews)
spectrum_figure  the Fd STD/mean spectra figure (Bokeh), shared with the dashboard
gallery          one representative point per impact type
case_report      the case report (hypoid report)
paper            the paper's figures and claims recomputed (hypoid report --paper)
paper_page       its HTML page
boundary         the exact-boundary section of the reports
"""
