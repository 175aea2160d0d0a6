"""The error-against-run-time sweep, the Mach band measurement and the lecture's figures."""



from refshade.tools import machbands


def test_mach_bands_are_measured_as_the_lecture_says():
    """Units: levels of 255 (jump), levels per pixel (kink); 1200 pixels across the sphere.

    A continuous profile's "jump" is only its second difference, |f''| < 0.01 level here;
    0.25 level leaves room for rounding. The exact profile's kink is its curvature over
    one pixel, below 0.05 level per pixel away from the terminator."""
    stats = {s.method: s for s in machbands.measure()[0]}
    assert stats["flat"].largest_jump > 10.0                       # constant shading jumps
    for method in ("gouraud", "phong", "exact"):
        assert stats[method].largest_jump < 0.25                   # the others are continuous
    assert stats["gouraud"].largest_kink > 10 * stats["exact"].largest_kink   # its slope breaks
    assert stats["phong"].largest_kink < stats["gouraud"].largest_kink / 2    # far less
    assert stats["exact"].largest_kink < 0.05
