"""Tools built on the core: the command line, checking other images, sweeps, figures, reports.

They may import the optional extras (matplotlib, tqdm, jinja2) and the peers; the
core (:mod:`refshade`) never imports them.
"""
