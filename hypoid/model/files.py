"""Reading small input documents (study configs, gear-pair system files): size-limited, UTF-8,
parse errors reported as a :class:`~hypoid.model.errors.ValidationError` naming the option."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

from hypoid.model.errors import ValidationError


def read_document(path, field: str, what: str, suffixes=(".json", ".toml"), max_bytes: int = 256 * 1024) -> dict:
    """The top-level object of a ``.json`` (or ``.toml``) file ``path``.

    ``field`` names the option in every error (``config``, ``system``); ``what`` says what the
    file is, for the size message.  Input documents are a few lines: a bigger file is a mistake
    (or an attack on the parser), so it is refused before it is read."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in suffixes:
        raise ValidationError(field, f"expected a {' or '.join(suffixes)} file, got {str(path)!r}")
    if not path.is_file():
        raise ValidationError(field, f"{str(path)!r} does not exist")
    size = path.stat().st_size
    if size > max_bytes:
        raise ValidationError(field, f"{str(path)!r} is {size} bytes; {what} is at most {max_bytes} bytes")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ValidationError(field, f"{str(path)!r} is not UTF-8 text") from None
    try:
        if suffix == ".json":
            doc = json.loads(text)
        else:

            doc = tomllib.loads(text)
    except (ValueError, RecursionError) as err:  # JSONDecodeError and TOMLDecodeError are ValueErrors
        raise ValidationError(field, f"{str(path)!r} is not valid {suffix[1:].upper()}: {err}") from None
    if not isinstance(doc, dict):
        raise ValidationError(field, "the top level must be a table / object")
    return doc
