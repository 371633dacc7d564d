"""The foundation every layer stands on: errors, checks, plain data into frozen
configuration, registries, the bundled files, and the compiled per-tick laws.
"""
