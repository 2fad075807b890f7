"""knotfield's front end: the viser app and the ``knotfield`` command line.

A thin layer over :mod:`robots` and :mod:`field`; nothing below imports it.
"""
