"""Symbolic Kane equations of combination vehicles and their truncated 3rd/5th-order form.

Empty until the derive/ issue lands; the tyre law it will expand is
:class:`combistab.engines.SchallamachTurner`.
"""
