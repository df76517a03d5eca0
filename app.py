"""The hypoid dashboard: ``panel serve app.py`` (or ``hypoid serve``)."""
from hypoid.components.dashboard import Dashboard

Dashboard().servable()
