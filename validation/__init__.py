"""Cross-checks of refshade against established renderers.

Each harness has the same shape: ``can_render(scene, method) -> reason or None``
and ``render(scene, method) -> image``; heavy imports happen only when a harness
runs. refshade itself never imports this package, except its CLI's ``compare``.
"""
