"""Common library of every TaPA service: key space, message schemas, codecs, bus helpers, config."""
