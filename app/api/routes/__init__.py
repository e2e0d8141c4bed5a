"""One router per resource; each handler validates, delegates to :mod:`app.services`."""
