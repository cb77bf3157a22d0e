"""Tables and figures built from a result store alone (records, arrays,
metrics.json, methods.json); nothing here imports or runs a method or Mitsuba."""
