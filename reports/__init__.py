"""Tables and figures built from stored results alone, never by re-running a
method. Not built yet: see issue 8."""
