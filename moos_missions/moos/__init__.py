"""MOOS in pure Python: the one place for MOOS wire and file-format code.

Codec, a pymoos-compatible client, a MOOSDB, .moos mission files and .alog files live here; the rest
of the project uses them from here.
"""
