"""The hypoid dashboard: ``panel serve app.py`` (or ``hypoid serve``)."""
from components.dashboard import Dashboard

Dashboard().servable()
