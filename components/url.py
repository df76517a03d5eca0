"""The page's URL query as a snapshot of the dashboard's state.

Panel's ``Location.sync`` writes one query parameter per change event, merged into the query
as it stands.  A change that sets off others breaks that: moving the load (``tp``) resets the
mesh harmonics inside ``tp``'s own event, so the harmonics' event was written first, next to
the old ``tp`` — the browser got a URL with the new harmonics and the old load (a link copied
then opens another case) and one history entry per cascade step.  :class:`UrlState` writes
every synced parameter on any change, so each URL the browser is sent is a whole, current
state, and the dependent change's write already holds the final one (the later write is equal,
so nothing more is sent): one URL, one history entry per change.

With ``defer`` (the dashboard passes its sweep runner's ``after_landing``) a change is written once
the sweep it starts has landed: the URL follows the spectra instead of racing them.

Reading happens once, when the session starts: the server's ``Location`` is built from the
page's request, so the query is the page's.  Each value is checked alone and only the valid
ones are applied, together (a load with its harmonics), so one bad value neither blocks nor
half-applies the others; the bad ones — a malformed list included, which Panel's parser drops
with only a log line — go to ``on_error`` so the page can say which were not applied.
"""
from __future__ import annotations

import json
import urllib.parse

import param


def parse_value(text: str):
    """A query value as the parameters take it: a number, a JSON list or object, else the text.

    ValueError for text that opens a list or object but is not valid JSON."""
    if text.startswith(("[", "{")):
        return json.loads(text)
    try:
        return int(text) if text.isdigit() else float(text)
    except ValueError:
        return text


def _serialize(obj: param.Parameterized, name: str) -> str | None:
    value = getattr(obj, name)
    if value is None:
        return None
    value = obj.param[name].serialize(value)
    return value if isinstance(value, str) else json.dumps(value)


class UrlState:
    """Keeps ``location``'s query equal to the synced parameters; see the module docstring."""

    def __init__(self, location, on_error=None, defer=None):
        self.location = location
        self.on_error = on_error
        self.defer = defer
        self._synced: list[tuple[param.Parameterized, dict[str, str]]] = []

    def sync(self, obj: param.Parameterized, mapping: dict[str, str]) -> None:
        """Apply the URL's values of ``obj``'s parameters (``{parameter: query name}``), then keep
        the URL following them."""
        self._read(obj, mapping)
        self._synced.append((obj, dict(mapping)))
        # after the watchers of default precedence: the change's sweep is requested by then
        obj.param.watch(self._on_change, list(mapping), precedence=1)
        self.write()

    def _on_change(self, *events) -> None:
        if self.defer is None:
            self.write()
        else:
            self.defer(self.write)

    def _read(self, obj: param.Parameterized, mapping: dict[str, str]) -> None:
        query = dict(urllib.parse.parse_qsl(self.location.search.lstrip("?")))
        good, bad = {}, {}
        for name, key in mapping.items():
            if key not in query:
                continue
            try:
                value = obj.param[name].deserialize(parse_value(query[key]))
            except Exception:  # a malformed list: reported, not dropped
                bad[key] = query[key]
                continue
            if value != getattr(obj, name):
                good[name] = value
        # each value checked alone, none left set and no watcher told
        old = {name: getattr(obj, name) for name in good}
        with param.discard_events(obj):
            for name in list(good):
                try:
                    setattr(obj, name, good[name])
                except Exception:
                    bad[mapping[name]] = good.pop(name)
            for name, value in old.items():
                setattr(obj, name, value)
        try:
            obj.param.update(**good)
        except Exception:  # valid alone, not together: apply none
            with param.discard_events(obj):
                obj.param.update(**old)
            bad.update({mapping[n]: v for n, v in good.items()})
        if bad and self.on_error is not None:
            self.on_error(bad)

    def write(self, *events) -> None:
        """Set the query to every synced parameter's current value (other query keys are kept)."""
        query = dict(urllib.parse.parse_qsl(self.location.search.lstrip("?")))
        for obj, mapping in self._synced:
            for name, key in mapping.items():
                text = _serialize(obj, name)
                if text is None:
                    query.pop(key, None)
                else:
                    query[key] = text
        search = "?" + urllib.parse.urlencode(query) if query else ""
        if search != self.location.search:
            self.location.search = search
